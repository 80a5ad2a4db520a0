# `python -m bimanual.export env=<level> format=robomimic|lerobot out=<path> [n=<episodes>] [overwrite=false]`:
# write an expert dataset in another project's file layout. Its own config directory, so that
# `env=` is a plain level name (the dataset to read), not the env config group.
env: zero_noise       # noise level: the dataset data/datasets/<scene>/<env>/<split>/
scene: reference      # scene variant (reference | realistic)
split: train          # train | val
format: robomimic     # robomimic (one HDF5 file) | lerobot (a LeRobot v3.0 folder; needs pip install -e .[lerobot])
out: ???              # output: a file for robomimic (exports/zero_noise.hdf5), a folder for lerobot (exports/zero_noise_lerobot)
n: null               # export the first n episodes (null: all)
overwrite: false      # true: replace an existing `out`
valid_fraction: 0.1   # robomimic: share of demos listed in mask/valid (the rest in mask/train)
split_seed: 0         # robomimic: the permutation that picks the mask/valid demos
root: data/datasets
originals: data/original  # lerobot: the original demos root; the split's start states go along (bimanual/start_demos.npz)
verify: true          # check the dataset's sha256 checksums before exporting
