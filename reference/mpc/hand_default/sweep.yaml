config: mpc
cwd: /work/wt/mpc
cfgs: /work/wt/mpc/cfgs
created: 20261222-013809
command: /tmp/hl-mpc-132f415 --config mpc -m seed=range(1,4) save_video=true --jobs 1 run_dir=results/mpc/hand_default
overrides:
- seed=range(1,4)
- save_video=true
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=1
  - save_video=true
  run_dir: 0_save_video=true,seed=1
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=2
  - save_video=true
  run_dir: 1_save_video=true,seed=2
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=3
  - save_video=true
  run_dir: 2_save_video=true,seed=3
  status: done
  exit_code: 0
