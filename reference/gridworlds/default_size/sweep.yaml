config: dqn
cwd: /work/wt/dqn
cfgs: /work/wt/dqn/cfgs
created: 20261222-014739
command: /tmp/dqnwork/hammerlab-dqn --config dqn -m env=gridworld_mines,gridworld_apple reward=sparse,shaped seed=range(1,6) --jobs 1 run_dir=results/gridworlds/default_size
overrides:
- env=gridworld_mines,gridworld_apple
- reward=sparse,shaped
- seed=range(1,6)
launcher:
  kind: local
  jobs: 2
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - env=gridworld_mines
  - reward=sparse
  - seed=1
  run_dir: 0_env=gridworld_mines,reward=sparse,seed=1
  status: done
  exit_code: 0
- index: 1
  overrides:
  - env=gridworld_mines
  - reward=sparse
  - seed=2
  run_dir: 1_env=gridworld_mines,reward=sparse,seed=2
  status: done
  exit_code: 0
- index: 2
  overrides:
  - env=gridworld_mines
  - reward=sparse
  - seed=3
  run_dir: 2_env=gridworld_mines,reward=sparse,seed=3
  status: done
  exit_code: 0
- index: 3
  overrides:
  - env=gridworld_mines
  - reward=sparse
  - seed=4
  run_dir: 3_env=gridworld_mines,reward=sparse,seed=4
  status: done
  exit_code: 0
- index: 4
  overrides:
  - env=gridworld_mines
  - reward=sparse
  - seed=5
  run_dir: 4_env=gridworld_mines,reward=sparse,seed=5
  status: done
  exit_code: 0
- index: 5
  overrides:
  - env=gridworld_mines
  - reward=shaped
  - seed=1
  run_dir: 5_env=gridworld_mines,reward=shaped,seed=1
  status: done
  exit_code: 0
- index: 6
  overrides:
  - env=gridworld_mines
  - reward=shaped
  - seed=2
  run_dir: 6_env=gridworld_mines,reward=shaped,seed=2
  status: done
  exit_code: 0
- index: 7
  overrides:
  - env=gridworld_mines
  - reward=shaped
  - seed=3
  run_dir: 7_env=gridworld_mines,reward=shaped,seed=3
  status: done
  exit_code: 0
- index: 8
  overrides:
  - env=gridworld_mines
  - reward=shaped
  - seed=4
  run_dir: 8_env=gridworld_mines,reward=shaped,seed=4
  status: done
  exit_code: 0
- index: 9
  overrides:
  - env=gridworld_mines
  - reward=shaped
  - seed=5
  run_dir: 9_env=gridworld_mines,reward=shaped,seed=5
  status: done
  exit_code: 0
- index: 10
  overrides:
  - env=gridworld_apple
  - reward=sparse
  - seed=1
  run_dir: 10_env=gridworld_apple,reward=sparse,seed=1
  status: done
  exit_code: 0
- index: 11
  overrides:
  - env=gridworld_apple
  - reward=sparse
  - seed=2
  run_dir: 11_env=gridworld_apple,reward=sparse,seed=2
  status: done
  exit_code: 0
- index: 12
  overrides:
  - env=gridworld_apple
  - reward=sparse
  - seed=3
  run_dir: 12_env=gridworld_apple,reward=sparse,seed=3
  status: done
  exit_code: 0
- index: 13
  overrides:
  - env=gridworld_apple
  - reward=sparse
  - seed=4
  run_dir: 13_env=gridworld_apple,reward=sparse,seed=4
  status: done
  exit_code: 0
- index: 14
  overrides:
  - env=gridworld_apple
  - reward=sparse
  - seed=5
  run_dir: 14_env=gridworld_apple,reward=sparse,seed=5
  status: done
  exit_code: 0
- index: 15
  overrides:
  - env=gridworld_apple
  - reward=shaped
  - seed=1
  run_dir: 15_env=gridworld_apple,reward=shaped,seed=1
  status: done
  exit_code: 0
- index: 16
  overrides:
  - env=gridworld_apple
  - reward=shaped
  - seed=2
  run_dir: 16_env=gridworld_apple,reward=shaped,seed=2
  status: done
  exit_code: 0
- index: 17
  overrides:
  - env=gridworld_apple
  - reward=shaped
  - seed=3
  run_dir: 17_env=gridworld_apple,reward=shaped,seed=3
  status: done
  exit_code: 0
- index: 18
  overrides:
  - env=gridworld_apple
  - reward=shaped
  - seed=4
  run_dir: 18_env=gridworld_apple,reward=shaped,seed=4
  status: done
  exit_code: 0
- index: 19
  overrides:
  - env=gridworld_apple
  - reward=shaped
  - seed=5
  run_dir: 19_env=gridworld_apple,reward=shaped,seed=5
  status: done
  exit_code: 0
