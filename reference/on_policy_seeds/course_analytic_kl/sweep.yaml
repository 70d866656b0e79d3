config: on_policy
cwd: /work/main
cfgs: /tmp/bg2/cfgs
created: 20261217-224418
command: /tmp/bg2/hl --config on_policy -m seed=range(6,16) agent.min_std=0.00001 pretrain_steps=10000 agent.kl_estimator=analytic eval_workers=1 --jobs 1 run_dir=results/on_policy_seeds/course_analytic_kl
overrides:
- seed=range(6,16)
- agent.min_std=0.00001
- pretrain_steps=10000
- agent.kl_estimator=analytic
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
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 0_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=6
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=7
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 1_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=7
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=8
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 2_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=8
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=9
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 3_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=9
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=10
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 4_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=10
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=11
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 5_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=11
  status: interrupted
  exit_code: 130
- index: 6
  overrides:
  - seed=12
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 6_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=12
  status: pending
  exit_code: null
- index: 7
  overrides:
  - seed=13
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 7_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=13
  status: pending
  exit_code: null
- index: 8
  overrides:
  - seed=14
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 8_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=14
  status: pending
  exit_code: null
- index: 9
  overrides:
  - seed=15
  - agent.min_std=0.00001
  - pretrain_steps=10000
  - agent.kl_estimator=analytic
  - eval_workers=1
  run_dir: 9_agent.kl_estimator=analytic,agent.min_std=0.00001,eval_workers=1,pretrain_steps=10000,seed=15
  status: pending
  exit_code: null
