config: tabular
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-161034
command: ./target/release/hammerlab --config tabular -m reward=sparse,shaped seed=range(1,6) --jobs 1 run_dir=results/gridworlds/tabular_apple
overrides:
- reward=sparse,shaped
- seed=range(1,6)
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - reward=sparse
  - seed=1
  run_dir: 0_reward=sparse,seed=1
  status: done
  exit_code: 0
- index: 1
  overrides:
  - reward=sparse
  - seed=2
  run_dir: 1_reward=sparse,seed=2
  status: done
  exit_code: 0
- index: 2
  overrides:
  - reward=sparse
  - seed=3
  run_dir: 2_reward=sparse,seed=3
  status: done
  exit_code: 0
- index: 3
  overrides:
  - reward=sparse
  - seed=4
  run_dir: 3_reward=sparse,seed=4
  status: done
  exit_code: 0
- index: 4
  overrides:
  - reward=sparse
  - seed=5
  run_dir: 4_reward=sparse,seed=5
  status: done
  exit_code: 0
- index: 5
  overrides:
  - reward=shaped
  - seed=1
  run_dir: 5_reward=shaped,seed=1
  status: done
  exit_code: 0
- index: 6
  overrides:
  - reward=shaped
  - seed=2
  run_dir: 6_reward=shaped,seed=2
  status: done
  exit_code: 0
- index: 7
  overrides:
  - reward=shaped
  - seed=3
  run_dir: 7_reward=shaped,seed=3
  status: done
  exit_code: 0
- index: 8
  overrides:
  - reward=shaped
  - seed=4
  run_dir: 8_reward=shaped,seed=4
  status: done
  exit_code: 0
- index: 9
  overrides:
  - reward=shaped
  - seed=5
  run_dir: 9_reward=shaped,seed=5
  status: done
  exit_code: 0
