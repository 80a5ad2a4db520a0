# `python train.py [algo=<name>] [env=<level>] [demos=N] [seed=S] [experiment=smoke] ...`
defaults:
  - env: zero_noise
  - algo: bc
  - logger: default
  - _self_
  - experiment: null

demos: 200        # expert episodes to train on: the first N of the dataset (50/100/200)
seed: 0
threads: 1        # torch CPU threads per run
run_tag: ""       # optional label; part of the run directory
smoke: false      # set by experiment=smoke

data:
  root: data/datasets
  originals: data/original
  generate_if_missing: true
  generate_n: 200      # episodes to generate when the dataset is missing (>= demos)
  workers: 2

eval:
  num_evals: 10        # evenly spaced over training
  rollouts: 10         # per evaluation, stepped as one batch
  horizon: ${env.task.eval_horizon}
  train_horizon: ${env.task.train_horizon}   # horizon of training rollouts (DAgger)
  save_best_rollouts: true

hydra:
  output_subdir: null   # the run saves its own resolved config; Hydra never rewrites a run dir
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [algo, env, demos, seed, run_tag, experiment]
  run:
    dir: outputs/runs/${algo.name}/${env.name}/demos${demos}_seed${seed}${suffix:${run_tag}}${suffix:${hydra:job.override_dirname}}
  sweep:
    dir: outputs/runs
    subdir: ${algo.name}/${env.name}/demos${demos}_seed${seed}${suffix:${run_tag}}${suffix:${hydra:job.override_dirname}}
