config: on_policy
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-211415
command: /tmp/hl-ppo --config on_policy -m seed=range(6,16) agent.min_std=0.00001 eval_workers=1 --jobs 1 run_dir=results/on_policy_seeds/course_actor
overrides:
- seed=range(6,16)
- agent.min_std=0.00001
- eval_workers=1
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=6
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 0_agent.min_std=0.00001,eval_workers=1,seed=6
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=7
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 1_agent.min_std=0.00001,eval_workers=1,seed=7
  status: interrupted
  exit_code: 130
- index: 2
  overrides:
  - seed=8
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 2_agent.min_std=0.00001,eval_workers=1,seed=8
  status: pending
  exit_code: null
- index: 3
  overrides:
  - seed=9
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 3_agent.min_std=0.00001,eval_workers=1,seed=9
  status: pending
  exit_code: null
- index: 4
  overrides:
  - seed=10
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 4_agent.min_std=0.00001,eval_workers=1,seed=10
  status: pending
  exit_code: null
- index: 5
  overrides:
  - seed=11
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 5_agent.min_std=0.00001,eval_workers=1,seed=11
  status: pending
  exit_code: null
- index: 6
  overrides:
  - seed=12
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 6_agent.min_std=0.00001,eval_workers=1,seed=12
  status: pending
  exit_code: null
- index: 7
  overrides:
  - seed=13
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 7_agent.min_std=0.00001,eval_workers=1,seed=13
  status: pending
  exit_code: null
- index: 8
  overrides:
  - seed=14
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 8_agent.min_std=0.00001,eval_workers=1,seed=14
  status: pending
  exit_code: null
- index: 9
  overrides:
  - seed=15
  - agent.min_std=0.00001
  - eval_workers=1
  run_dir: 9_agent.min_std=0.00001,eval_workers=1,seed=15
  status: pending
  exit_code: null
