# `python -m bimanual.demos env=<level> [scene=<variant>] n=<episodes>`: original demos + expert datasets.
env: zero_noise  # noise level: conf/train/env/<env>.yaml (zero_noise | low_noise | high_noise)
scene: reference # scene variant: conf/train/scene/<scene>.yaml (reference | realistic)

n: 200          # training episodes (successful expert episodes kept)
n_val: 50       # validation episodes (own seeds); 0 to skip
workers: 2      # processes
seed: 0         # base seed: demo i of a split always gets the same seed
root: data/datasets
originals: data/original
import_path: null  # .npz of original demos recorded elsewhere (see bimanual/demos.py)
progress: true
lock_timeout_s: 7200  # how long to wait for another job generating the same dataset
max_attempts: null   # expert episodes tried per split for its n successes; null: 10 n + 100
