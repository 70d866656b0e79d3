config: on_policy
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261213-145654
command: ./target/release/hammerlab --config on_policy -m seed=range(1,7) agent.min_std=0.00001,0.1 num_train_frames=0 num_eval_episodes=200 eval_workers=1 --jobs 1
overrides:
- seed=range(1,7)
- agent.min_std=0.00001,0.1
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
  - seed=1
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 0_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=1
  status: done
  exit_code: 0
- index: 1
  overrides:
  - seed=1
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 1_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=1
  status: done
  exit_code: 0
- index: 2
  overrides:
  - seed=2
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 2_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=2
  status: done
  exit_code: 0
- index: 3
  overrides:
  - seed=2
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 3_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=2
  status: done
  exit_code: 0
- index: 4
  overrides:
  - seed=3
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 4_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=3
  status: done
  exit_code: 0
- index: 5
  overrides:
  - seed=3
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 5_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=3
  status: done
  exit_code: 0
- index: 6
  overrides:
  - seed=4
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 6_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=4
  status: done
  exit_code: 0
- index: 7
  overrides:
  - seed=4
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 7_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=4
  status: done
  exit_code: 0
- index: 8
  overrides:
  - seed=5
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 8_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=5
  status: done
  exit_code: 0
- index: 9
  overrides:
  - seed=5
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 9_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=5
  status: done
  exit_code: 0
- index: 10
  overrides:
  - seed=6
  - agent.min_std=0.00001
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 10_agent.min_std=0.00001,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=6
  status: done
  exit_code: 0
- index: 11
  overrides:
  - seed=6
  - agent.min_std=0.1
  - num_train_frames=0
  - num_eval_episodes=200
  - eval_workers=1
  run_dir: 11_agent.min_std=0.1,eval_workers=1,num_eval_episodes=200,num_train_frames=0,seed=6
  status: done
  exit_code: 0
