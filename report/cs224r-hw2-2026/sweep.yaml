config: homework:cs224r-hw2-2026
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261222-064302
command: target/release/hammerlab homework cs224r-hw2-2026 run_dir=report/cs224r-hw2-2026
overrides:
- run_dir=report/cs224r-hw2-2026
launcher:
  kind: local
  jobs: null
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - agent.num_critics=10
  - utd=5
  - num_train_frames=40000
  - agent.learner_threads=2
  - eval_workers=2
  - seed=1
  run_dir: problem3/critics=10,utd=5/seed=1
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 1319.0
  threads: 2
  wall_s: 1572.667340818
- index: 1
  overrides:
  - agent.num_critics=10
  - utd=5
  - num_train_frames=40000
  - agent.learner_threads=2
  - eval_workers=2
  - seed=2
  run_dir: problem3/critics=10,utd=5/seed=2
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 1319.0
  threads: 2
  wall_s: 1588.351078225
- index: 2
  overrides:
  - agent.num_critics=10
  - utd=5
  - num_train_frames=40000
  - agent.learner_threads=2
  - eval_workers=2
  - seed=3
  run_dir: problem3/critics=10,utd=5/seed=3
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 1319.0
  threads: 2
  wall_s: 1438.886463321
- index: 3
  overrides:
  - eval_workers=1
  - seed=1
  run_dir: problem2/ppo/seed=1
  status: done
  exit_code: 0
  config: on_policy
  expected_s: 525.0
  wall_s: 590.548140249
- index: 4
  overrides:
  - eval_workers=1
  - seed=2
  run_dir: problem2/ppo/seed=2
  status: done
  exit_code: 0
  config: on_policy
  expected_s: 525.0
  wall_s: 593.859698079
- index: 5
  overrides:
  - eval_workers=1
  - seed=3
  run_dir: problem2/ppo/seed=3
  status: done
  exit_code: 0
  config: on_policy
  expected_s: 525.0
  wall_s: 593.874127353
- index: 6
  overrides:
  - agent.num_critics=2
  - utd=1
  - num_train_frames=100000
  - agent.learner_threads=1
  - eval_workers=1
  - seed=1
  run_dir: problem3/critics=2,utd=1/seed=1
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 508.0
  wall_s: 670.36981337
- index: 7
  overrides:
  - agent.num_critics=2
  - utd=1
  - num_train_frames=100000
  - agent.learner_threads=1
  - eval_workers=1
  - seed=2
  run_dir: problem3/critics=2,utd=1/seed=2
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 508.0
  wall_s: 674.353877392
- index: 8
  overrides:
  - agent.num_critics=2
  - utd=1
  - num_train_frames=100000
  - agent.learner_threads=1
  - eval_workers=1
  - seed=3
  run_dir: problem3/critics=2,utd=1/seed=3
  status: done
  exit_code: 0
  config: off_policy
  expected_s: 508.0
  wall_s: 684.185162017
- index: 9
  overrides: []
  run_dir: problem1/scenarios
  status: done
  exit_code: 0
  config: gridworld
  wall_s: 0.306163307
