# Scripted-expert demos for BC (SPEC §4): `hammerlab demos` / `make demos`.
defaults:
  - env: hammer
  - _self_
job: demos
seed: 0
num_demos: 20
out_dir: demos
