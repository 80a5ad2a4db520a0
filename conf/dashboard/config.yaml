# `python -m sweeps.dashboard [runs=...] [optuna=...] [port=...]` (`make dashboard`)
defaults:
  - override hydra/job_logging: stdout
  - _self_

runs: outputs/runs        # TensorBoard's logdir: every run's tensorboard/ folder below it
optuna: outputs/optuna    # one optuna-dashboard per <study>.db here
report: outputs/report    # the static report (python -m sweeps.report), linked as a file
host: 127.0.0.1
port: 6006                # TensorBoard (a free port instead when in use)
optuna_port: 8080         # the first study's optuna-dashboard; the next ones count up
start_timeout_s: 60

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
