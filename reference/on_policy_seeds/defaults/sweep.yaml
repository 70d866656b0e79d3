config: on_policy
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-203718
command: /tmp/hl-ppo --config on_policy -m seed=range(6,16) eval_workers=1 --jobs 1 run_dir=results/on_policy_seeds/defaults
overrides:
- seed=range(6,16)
- eval_workers=1
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=6
  - eval_workers=1
  run_dir: 0_eval_workers=1,seed=6
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=7
  - eval_workers=1
  run_dir: 1_eval_workers=1,seed=7
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=8
  - eval_workers=1
  run_dir: 2_eval_workers=1,seed=8
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=9
  - eval_workers=1
  run_dir: 3_eval_workers=1,seed=9
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=10
  - eval_workers=1
  run_dir: 4_eval_workers=1,seed=10
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=11
  - eval_workers=1
  run_dir: 5_eval_workers=1,seed=11
  status: done
  exit_code: 0
- index: 6
  overrides:
  - seed=12
  - eval_workers=1
  run_dir: 6_eval_workers=1,seed=12
  status: done
  exit_code: 0
- index: 7
  overrides:
  - seed=13
  - eval_workers=1
  run_dir: 7_eval_workers=1,seed=13
  status: done
  exit_code: 0
- index: 8
  overrides:
  - seed=14
  - eval_workers=1
  run_dir: 8_eval_workers=1,seed=14
  status: done
  exit_code: 0
- index: 9
  overrides:
  - seed=15
  - eval_workers=1
  run_dir: 9_eval_workers=1,seed=15
  status: done
  exit_code: 0
