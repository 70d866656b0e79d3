config: on_policy
cwd: /work/main
cfgs: /tmp/bg2/cfgs
created: 20261217-224718
command: /tmp/bg2/hl --config on_policy -m seed=range(16,21) num_envs=4 eval_workers=1 --jobs 1 run_dir=results/on_policy_vec/num_envs=4
overrides:
- seed=range(16,21)
- num_envs=4
- eval_workers=1
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=16
  - num_envs=4
  - eval_workers=1
  run_dir: 0_eval_workers=1,num_envs=4,seed=16
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=17
  - num_envs=4
  - eval_workers=1
  run_dir: 1_eval_workers=1,num_envs=4,seed=17
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=18
  - num_envs=4
  - eval_workers=1
  run_dir: 2_eval_workers=1,num_envs=4,seed=18
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=19
  - num_envs=4
  - eval_workers=1
  run_dir: 3_eval_workers=1,num_envs=4,seed=19
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=20
  - num_envs=4
  - eval_workers=1
  run_dir: 4_eval_workers=1,num_envs=4,seed=20
  status: done
  exit_code: 0
