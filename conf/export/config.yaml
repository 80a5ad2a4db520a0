# `python -m bimanual.export env=<level> format=robomimic out=<path> [overwrite=false] [split=train]`:
# write an expert dataset in another project's file layout. Its own config directory, so that
# `env=` is a plain level name (the dataset to read), not the env config group.
env: zero_noise       # noise level: the dataset data/datasets/<scene>/<env>/<split>/
scene: reference      # scene variant (reference | realistic)
split: train          # train | val
format: robomimic     # robomimic (HDF5); see bimanual/export.py
out: ???              # output file, e.g. exports/zero_noise_train.hdf5
overwrite: false      # true: replace an existing `out`
valid_fraction: 0.1   # share of demos listed in mask/valid (the rest in mask/train)
split_seed: 0         # the permutation that picks the mask/valid demos
root: data/datasets
verify: true          # check the dataset's sha256 checksums before exporting
