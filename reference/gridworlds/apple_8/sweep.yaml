config: dqn
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-161057
command: /tmp/hammerlab-grid --config dqn -m env=gridworld_apple env.size=8 reward=sparse,shaped --jobs 2 run_dir=results/gridworlds/apple_8
overrides:
- env=gridworld_apple
- env.size=8
- reward=sparse,shaped
launcher:
  kind: local
  jobs: 2
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - env=gridworld_apple
  - env.size=8
  - reward=sparse
  run_dir: 0_env.size=8,env=gridworld_apple,reward=sparse
  status: done
  exit_code: 0
- index: 1
  overrides:
  - env=gridworld_apple
  - env.size=8
  - reward=shaped
  run_dir: 1_env.size=8,env=gridworld_apple,reward=shaped
  status: done
  exit_code: 0
