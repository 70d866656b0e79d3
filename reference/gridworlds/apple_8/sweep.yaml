config: dqn
cwd: /work/wt/dqn
cfgs: /work/wt/dqn/cfgs
created: 20261222-030827
command: /tmp/dqnwork/hammerlab-dqn --config dqn -m env=gridworld_apple env.size=8 reward=sparse,shaped --jobs 2 run_dir=results/gridworlds/apple_8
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
