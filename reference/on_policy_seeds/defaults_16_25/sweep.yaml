config: on_policy
cwd: /work/main
cfgs: /tmp/bg/cfgs
created: 20261217-205847
command: /tmp/bg/hl --config on_policy -m seed=range(16,26) eval_workers=1 --jobs 1 run_dir=results/on_policy_seeds/defaults_16_25
overrides:
- seed=range(16,26)
- eval_workers=1
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=16
  - eval_workers=1
  run_dir: 0_eval_workers=1,seed=16
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=17
  - eval_workers=1
  run_dir: 1_eval_workers=1,seed=17
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=18
  - eval_workers=1
  run_dir: 2_eval_workers=1,seed=18
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=19
  - eval_workers=1
  run_dir: 3_eval_workers=1,seed=19
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=20
  - eval_workers=1
  run_dir: 4_eval_workers=1,seed=20
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=21
  - eval_workers=1
  run_dir: 5_eval_workers=1,seed=21
  status: done
  exit_code: 0
- index: 6
  overrides:
  - seed=22
  - eval_workers=1
  run_dir: 6_eval_workers=1,seed=22
  status: done
  exit_code: 0
- index: 7
  overrides:
  - seed=23
  - eval_workers=1
  run_dir: 7_eval_workers=1,seed=23
  status: done
  exit_code: 0
- index: 8
  overrides:
  - seed=24
  - eval_workers=1
  run_dir: 8_eval_workers=1,seed=24
  status: done
  exit_code: 0
- index: 9
  overrides:
  - seed=25
  - eval_workers=1
  run_dir: 9_eval_workers=1,seed=25
  status: done
  exit_code: 0
