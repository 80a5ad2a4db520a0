# `python train.py [algo=<name>] [env=<level>] [budget=paper|cpu|smoke] [demos=N] [seed=S] ...`
# Precedence: algo/<name>.yaml (hyperparameters) < tuned/<study>.yaml (searched ones) <
# budget/<budget>/<name>.yaml (training length) < experiment < anything on the command line.
defaults:
  - _self_
  - algo: bc             # the algorithm and its hyperparameters
  - tuned: null          # a searched best set (sweeps.hp_analysis)
  - budget: paper        # training length: the paper's or reduced
  - budget@algo: ${budget}/${algo}
  - logger: default      # csv + tensorboard + offline wandb
  - env: zero_noise      # noise level of the task
  - scene: reference     # grasp physics: the reference's, or a realistic one
  - experiment: null     # a preset of the paper's protocol
  - hparams_search: null # with -m: an Optuna study

demos: 200        # expert episodes to train on: the first N (the paper: 50/100/200)
seed: 0           # every random stream of the run derives from it
threads: 1        # torch CPU threads per run (CPU only)
device: auto      # auto (CUDA if available) | cpu | cuda | cuda:N; simulation on CPU
precision: "32"   # 32 (fp32) | tf32 (TF32 matmuls on CUDA) | bf16 (autocast: ACT, Diffusion)
progress: true    # one progress bar for the whole run, with its ETA
stop_after_evals: 0  # end after this many evaluations, checkpoint kept (the same command without it continues); 0: run to the end
checkpoint_every: 0  # also checkpoint every N training steps (the algorithm's unit) between evaluations; 0: at evaluations only
run_tag: ""       # optional label; part of the run directory
study: null       # set by hparams_search=<algo>: the Optuna study this run is a trial of
trial: null       # set by the Optuna sweeper: the trial's number in its study

data:
  root: data/datasets
  originals: data/original
  generate_if_missing: true
  generate_n: 200      # episodes to generate when the dataset is missing (>= demos)
  generate_n_val: 50   # validation episodes to generate when eval.starts=val or eval.validation needs them
  workers: 2
  lock_timeout_s: 7200 # how long a job waits for another one generating the same dataset
  max_attempts: null   # expert episodes a generated split may try for its successes; null: 10 n + 100

eval:
  num_evals: 10        # evenly spaced over training
  rollouts: 10         # per evaluation, stepped as one batch
  workers: 1           # processes that step the simulations (rollouts: a multiple of it; 1: this process)
  policy_block: 10     # rollouts per network call while acting: a fixed shape keeps rollout i the same for any batch size
  validation: true     # at every evaluation: losses, action errors and diagnostics on held-out expert data (the val split)
  val_rows: 64         # held-out transitions used (evenly spaced over the val split)
  starts: train        # train: original demos of the training split (the paper) | val: held out
  horizon: ${env.task.eval_horizon}
  train_horizon: ${env.task.train_horizon}   # horizon of training rollouts (DAgger)
  other_mode: true     # also evaluate a Gaussian policy's other action mode (mean <-> sample) on the same starts and streams, reported beside the protocol's (which alone picks the best evaluation): doubles BC's, DAgger's and GAIL's evaluation time
  save_best_rollouts: true
  save_all_rollouts: false  # true: every evaluation's rollouts too, rollouts/eval<k>.npz (sweeps.failures --eval k)
  video: false         # true: when the run ends, record the best evaluation's first rollout (video.py)

hydra:
  output_subdir: null   # the run saves its own resolved config; Hydra never rewrites a run dir
  callbacks:
    job_summary:        # a multirun ends with a table of its jobs (bimanual/multirun.py)
      _target_: bimanual.multirun.JobSummary
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [algo, env, demos, seed, run_tag, experiment, budget, threads, progress, device, logger, checkpoint_every, stop_after_evals,
                       data.root, data.originals, data.workers, data.lock_timeout_s]
  run:
    dir: outputs/runs/${algo.name}/${env.name}/${budget}/demos${demos}_seed${seed}${suffix:${run_tag}}${suffix:${hydra:job.override_dirname}}
  sweep:
    dir: outputs/runs
    subdir: ${algo.name}/${env.name}/${budget}/demos${demos}_seed${seed}${suffix:${run_tag}}${suffix:${hydra:job.override_dirname}}
