# `hammerlab render --policy expert`: MP4 of expert episodes, rendered headless (OSMesa).
defaults:
  - env: hammer
  - _self_
job: render
seed: 0
episodes: 2
out: results/videos/expert.mp4
render:
  width: 480
  height: 480
  shadows: false
  multisample: false
