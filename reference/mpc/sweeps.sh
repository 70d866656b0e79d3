#!/usr/bin/env bash
# The committed MPC runs (docs/mpc.md): six -m sweeps, run from the repository root
# after `make build`, into results/mpc/ (then `python3 reference/compact.py` and move the
# folders to reference/mpc/ to replace the committed ones). Each run writes
# videos/mpc.mp4 (not committed).
#   bash reference/mpc/sweeps.sh          # all six, one job at a time (each planner on 2 threads)
set -euo pipefail
HL=${HL:-target/release/hammerlab}
# The bars: the defaults on 3 seeds.
$HL --config mpc -m 'seed=range(1,4)' save_video=true --jobs 1 run_dir=results/mpc/hand_default
$HL --config mpc task=quadruped -m 'seed=range(1,4)' save_video=true --jobs 1 run_dir=results/mpc/quadruped_default
# The hand's bar over seeds 1-20 (no videos).
$HL --config mpc -m 'seed=range(1,21)' --jobs 1 run_dir=results/mpc/hand_seeds
# The same with 20 candidates per planning step (the course's MJPC hand task uses 10).
$HL --config mpc task.planner.samples=20 -m 'seed=range(1,21)' --jobs 1 run_dir=results/mpc/hand_seeds_n20
# The handout's three hand runs (2a: [20,3,10,0.1] horizon 2.5; 2b: [20,3,10,1] horizon 0.25;
# 2c: [0,0,0,1] horizon 2.5), as the product of the weights with both horizons.
$HL --config mpc -m 'cost.w=[20,3,10,0.1],[20,3,10,1],[0,0,0,1]' planner.horizon=0.25,2.5 save_video=true --jobs 1 run_dir=results/mpc/hand_handout
# A Table 1 for the quadruped: w0 height weight, w1 position weight, w2 speed, w3 turn rate.
$HL --config mpc task=quadruped duration=10 -m 'cost.w=[1,5,0.25,-0.25],[0,5,0.25,-0.25],[1,0,0.25,-0.25],[1,5,0.25,0.25],[1,5,0.5,-0.5],[1,5,0,0]' save_video=true --jobs 1 run_dir=results/mpc/quadruped_table
