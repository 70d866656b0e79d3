config: her
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261222-092920
command: target/release/hammerlab --config her learner_threads=1 -m seed=range(1,6) --jobs 1 run_dir=reference/physics/fast/her
overrides:
- learner_threads=1
- seed=range(1,6)
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - learner_threads=1
  - seed=1
  run_dir: 0_learner_threads=1,seed=1
  status: done
  exit_code: 0
  expected_s: 46.0
  wall_s: 51.372577492
- index: 1
  overrides:
  - learner_threads=1
  - seed=2
  run_dir: 1_learner_threads=1,seed=2
  status: done
  exit_code: 0
  expected_s: 46.0
  wall_s: 52.474014711
- index: 2
  overrides:
  - learner_threads=1
  - seed=3
  run_dir: 2_learner_threads=1,seed=3
  status: done
  exit_code: 0
  expected_s: 46.0
  wall_s: 59.78999834
- index: 3
  overrides:
  - learner_threads=1
  - seed=4
  run_dir: 3_learner_threads=1,seed=4
  status: done
  exit_code: 0
  expected_s: 46.0
  wall_s: 61.294717498
- index: 4
  overrides:
  - learner_threads=1
  - seed=5
  run_dir: 4_learner_threads=1,seed=5
  status: done
  exit_code: 0
  expected_s: 46.0
  wall_s: 51.67905574
