# Scripted-expert demos for BC (SPEC §4): `hammerlab demos` / `make demos`.
defaults:
  - env: hammer
  - _self_
job: demos
seed: 1   # the committed demos/ are seed 1 (tests/it/demos.rs checks them)
num_demos: 20
out_dir: demos
