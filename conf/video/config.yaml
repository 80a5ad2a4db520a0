# Its own config directory, as evaluate.py's. All video settings and their defaults live here.
# `python video.py run=<run dir> [rollouts=3] [camera=front] [ckpt=best|last] [out=<dir>]
#  [every=4] [width=320] [height=240] [strip_frames=4] [max_steps=N] [device=...]`
defaults:
  - override hydra/job_logging: stdout
  - _self_

run: ???          # a run directory of train.py (holds config.yaml and policy/ / checkpoint.pt)
ckpt: best        # best: policy/ | last: checkpoint.pt (as evaluate.py)
rollouts: 3       # one mp4 and one PNG strip per rollout
camera: front     # front | pegs (cameras of the scene)
width: 320
height: 240
every: 4          # render every k-th control step (about 28 fps of real time)
fps: null         # null: real time, 1 / (every * control_dt)
strip_frames: 4   # frames side by side in each rollout's PNG strip (first to last, evenly spaced)
max_steps: null   # null: the run's eval.horizon; or a shorter horizon for a quick look
out: null         # null: <run>/videos
device: null           # null: the run's own device (CPU when this machine has no CUDA)

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
