config: on_policy
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261216-214934
command: /tmp/hl-new --config on_policy -m seed=range(6,16) +agent.std_straight_through=true num_train_frames=0 num_eval_episodes=200 eval_workers=1 --jobs 1 run_dir=results/on_policy_bc/seeds_6_15_straight_through
overrides:
- seed=range(6,16)
- +agent.std_straight_through=true
- num_train_frames=0
- num_eval_episodes=200
- eval_workers=1
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=6
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 0_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=6
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=7
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 1_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=7
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=8
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 2_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=8
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=9
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 3_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=9
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=10
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 4_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=10
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=11
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 5_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=11
  status: done
  exit_code: 0
- index: 6
  overrides:
  - seed=12
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 6_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=12
  status: done
  exit_code: 0
- index: 7
  overrides:
  - seed=13
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 7_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=13
  status: done
  exit_code: 0
- index: 8
  overrides:
  - seed=14
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 8_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=14
  status: done
  exit_code: 0
- index: 9
  overrides:
  - seed=15
  - +agent.std_straight_through=true
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 9_+agent.std_straight_through=true,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=15
  status: done
  exit_code: 0
