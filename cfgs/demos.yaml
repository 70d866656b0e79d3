# Scripted-expert demos for BC, in the layout of the CS224R HW2 starter code's 20
# `demo_{k}_{len}.npz`: `hammerlab demos` / `make demos`.
defaults:
  - env: hammer
  - _self_
job: demos
seed: 1   # the committed demos/ are seed 1 (tests/it/demos.rs checks them)
num_demos: 20
out_dir: demos
