# `hammerlab render --policy expert`: MP4 of expert episodes, rendered headless (OSMesa).
# `hammerlab render --policy RUN_DIR`: a trained run's checkpoint (episodes, out and render.* apply).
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
  camera: free            # free (the four values below) or a camera of the scene: topview, corner, corner2, corner3, corner4, behindGripper, gripperPOV
  azimuth: 15.0           # degrees
  elevation: -22.5        # degrees
  distance: 0.75          # metres to lookat
  lookat: [-0.15, 0.60, 0.25]
  shadows: false
  multisample: false
