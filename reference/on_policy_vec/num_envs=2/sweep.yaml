config: on_policy
cwd: /work/main
cfgs: /tmp/bg/cfgs
created: 20261218-000426
command: /tmp/bg/hammerlab --config on_policy -m seed=range(16,21) num_envs=2 eval_workers=1 --jobs 2 run_dir=results/on_policy_vec/num_envs=2
overrides:
- seed=range(16,21)
- num_envs=2
- eval_workers=1
launcher:
  kind: local
  jobs: 2
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=16
  - num_envs=2
  - eval_workers=1
  run_dir: 0_eval_workers=1,num_envs=2,seed=16
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=17
  - num_envs=2
  - eval_workers=1
  run_dir: 1_eval_workers=1,num_envs=2,seed=17
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=18
  - num_envs=2
  - eval_workers=1
  run_dir: 2_eval_workers=1,num_envs=2,seed=18
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=19
  - num_envs=2
  - eval_workers=1
  run_dir: 3_eval_workers=1,num_envs=2,seed=19
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=20
  - num_envs=2
  - eval_workers=1
  run_dir: 4_eval_workers=1,num_envs=2,seed=20
  status: done
  exit_code: 0
