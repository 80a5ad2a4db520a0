# `python -m sweeps.hp_analysis study=<name> [storage=<url>] [top=30] [out=<file>]`
defaults:
  - override hydra/job_logging: stdout
  - _self_

study: ???       # e.g. bc_zero_noise (hparams_search names studies <algo>_<env>)
storage: null    # null: sqlite:///outputs/optuna/<study>.db (the sweeper's default)
top: 30          # parameter sets printed
out: null        # null: conf/train/tuned/<study>.yaml, used as `python train.py tuned=<study>`

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
