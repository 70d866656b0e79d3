config: mpc
cwd: /work/main
cfgs: /work/main/cfgs
created: 20261222-092313
command: target/release/hammerlab --config mpc -m seed=range(1,21) --jobs 1 run_dir=reference/mpc/hand_seeds
overrides:
- seed=range(1,21)
launcher:
  kind: local
  jobs: 1
  threads_per_job: 1
jobs:
- index: 0
  overrides:
  - seed=1
  run_dir: 0_seed=1
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.43478388
- index: 1
  overrides:
  - seed=2
  run_dir: 1_seed=2
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 13.83230785
- index: 2
  overrides:
  - seed=3
  run_dir: 2_seed=3
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 14.224681634
- index: 3
  overrides:
  - seed=4
  run_dir: 3_seed=4
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 16.655332878
- index: 4
  overrides:
  - seed=5
  run_dir: 4_seed=5
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 14.430218906
- index: 5
  overrides:
  - seed=6
  run_dir: 5_seed=6
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.228056089
- index: 6
  overrides:
  - seed=7
  run_dir: 6_seed=7
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.86783755
- index: 7
  overrides:
  - seed=8
  run_dir: 7_seed=8
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 13.73021738
- index: 8
  overrides:
  - seed=9
  run_dir: 8_seed=9
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 17.631349816
- index: 9
  overrides:
  - seed=10
  run_dir: 9_seed=10
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.840122024
- index: 10
  overrides:
  - seed=11
  run_dir: 10_seed=11
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.04152108
- index: 11
  overrides:
  - seed=12
  run_dir: 11_seed=12
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 16.237361675
- index: 12
  overrides:
  - seed=13
  run_dir: 12_seed=13
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 13.430564462
- index: 13
  overrides:
  - seed=14
  run_dir: 13_seed=14
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 13.845657862
- index: 14
  overrides:
  - seed=15
  run_dir: 14_seed=15
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.940604240999999
- index: 15
  overrides:
  - seed=16
  run_dir: 15_seed=16
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 14.642826482
- index: 16
  overrides:
  - seed=17
  run_dir: 16_seed=17
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.242057331
- index: 17
  overrides:
  - seed=18
  run_dir: 17_seed=18
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 15.754758602999999
- index: 18
  overrides:
  - seed=19
  run_dir: 18_seed=19
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 13.423784749
- index: 19
  overrides:
  - seed=20
  run_dir: 19_seed=20
  status: done
  exit_code: 0
  expected_s: 27.272727272727273
  wall_s: 14.255693667
