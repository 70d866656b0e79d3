config: on_policy
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-214056
command: /tmp/hl-ppo --config on_policy -m seed=range(6,16) pretrain_steps=30000 eval_workers=1 --jobs 1 run_dir=results/on_policy_seeds/bc30k
overrides:
- seed=range(6,16)
- pretrain_steps=30000
- eval_workers=1
launcher:
  kind: local
  jobs: 2
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=6
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 0_eval_workers=1,pretrain_steps=30000,seed=6
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=7
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 1_eval_workers=1,pretrain_steps=30000,seed=7
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=8
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 2_eval_workers=1,pretrain_steps=30000,seed=8
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=9
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 3_eval_workers=1,pretrain_steps=30000,seed=9
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=10
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 4_eval_workers=1,pretrain_steps=30000,seed=10
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=11
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 5_eval_workers=1,pretrain_steps=30000,seed=11
  status: done
  exit_code: 0
- index: 6
  overrides:
  - seed=12
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 6_eval_workers=1,pretrain_steps=30000,seed=12
  status: done
  exit_code: 0
- index: 7
  overrides:
  - seed=13
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 7_eval_workers=1,pretrain_steps=30000,seed=13
  status: done
  exit_code: 0
- index: 8
  overrides:
  - seed=14
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 8_eval_workers=1,pretrain_steps=30000,seed=14
  status: done
  exit_code: 0
- index: 9
  overrides:
  - seed=15
  - pretrain_steps=30000
  - eval_workers=1
  run_dir: 9_eval_workers=1,pretrain_steps=30000,seed=15
  status: done
  exit_code: 0
