config: mpc
cwd: /work/wt/mpc
cfgs: /work/wt/mpc/cfgs
created: 20261222-021144
command: /tmp/hl-mpc-132f415 --config mpc task=quadruped duration=10 -m cost.w=[1,5,0.25,-0.25],[0,5,0.25,-0.25],[1,0,0.25,-0.25],[1,5,0.25,0.25],[1,5,0.5,-0.5],[1,5,0,0] save_video=true --jobs 1 run_dir=results/mpc/quadruped_table
overrides:
- task=quadruped
- duration=10
- cost.w=[1,5,0.25,-0.25],[0,5,0.25,-0.25],[1,0,0.25,-0.25],[1,5,0.25,0.25],[1,5,0.5,-0.5],[1,5,0,0]
- save_video=true
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[1,5,0.25,-0.25]
  - save_video=true
  run_dir: 0_cost.w=[1,5,0.25,-0.25],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
- index: 1
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[0,5,0.25,-0.25]
  - save_video=true
  run_dir: 1_cost.w=[0,5,0.25,-0.25],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
- index: 2
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[1,0,0.25,-0.25]
  - save_video=true
  run_dir: 2_cost.w=[1,0,0.25,-0.25],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
- index: 3
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[1,5,0.25,0.25]
  - save_video=true
  run_dir: 3_cost.w=[1,5,0.25,0.25],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
- index: 4
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[1,5,0.5,-0.5]
  - save_video=true
  run_dir: 4_cost.w=[1,5,0.5,-0.5],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
- index: 5
  overrides:
  - task=quadruped
  - duration=10
  - cost.w=[1,5,0,0]
  - save_video=true
  run_dir: 5_cost.w=[1,5,0,0],duration=10,save_video=true,task=quadruped
  status: done
  exit_code: 0
