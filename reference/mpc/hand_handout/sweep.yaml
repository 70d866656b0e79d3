config: mpc
cwd: /work/mpc
cfgs: /work/mpc/cfgs
created: 20261216-181039
command: /tmp/hl-mpc --config mpc -m cost.w=[20,3,10,0.1],[20,3,10,1],[0,0,0,1] planner.horizon=0.25,2.5 save_video=true --jobs 1 run_dir=results/mpc/hand_handout
overrides:
- cost.w=[20,3,10,0.1],[20,3,10,1],[0,0,0,1]
- planner.horizon=0.25,2.5
- save_video=true
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - cost.w=[20,3,10,0.1]
  - planner.horizon=0.25
  - save_video=true
  run_dir: 0_cost.w=[20,3,10,0.1],planner.horizon=0.25,save_video=true
  status: done
  exit_code: 0
- index: 1
  overrides:
  - cost.w=[20,3,10,0.1]
  - planner.horizon=2.5
  - save_video=true
  run_dir: 1_cost.w=[20,3,10,0.1],planner.horizon=2.5,save_video=true
  status: done
  exit_code: 0
- index: 2
  overrides:
  - cost.w=[20,3,10,1]
  - planner.horizon=0.25
  - save_video=true
  run_dir: 2_cost.w=[20,3,10,1],planner.horizon=0.25,save_video=true
  status: done
  exit_code: 0
- index: 3
  overrides:
  - cost.w=[20,3,10,1]
  - planner.horizon=2.5
  - save_video=true
  run_dir: 3_cost.w=[20,3,10,1],planner.horizon=2.5,save_video=true
  status: done
  exit_code: 0
- index: 4
  overrides:
  - cost.w=[0,0,0,1]
  - planner.horizon=0.25
  - save_video=true
  run_dir: 4_cost.w=[0,0,0,1],planner.horizon=0.25,save_video=true
  status: done
  exit_code: 0
- index: 5
  overrides:
  - cost.w=[0,0,0,1]
  - planner.horizon=2.5
  - save_video=true
  run_dir: 5_cost.w=[0,0,0,1],planner.horizon=2.5,save_video=true
  status: done
  exit_code: 0
