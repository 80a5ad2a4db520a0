# @package _global_
# GAIL at the paper's budget: 8000 iterations of 16 rollouts (128 000 rollouts of 1600 steps),
# 200 demos, the default scene. About a day on 2 cores, so it checkpoints every 25 iterations
# (a few minutes) and runs as the campaign `gail_paper`, which carries its checkpoint from
# session to session: `python -m sweeps.campaign run gail_paper --jobs 2`.
defaults:
  - override /budget: paper
demos: 200
checkpoint_every: 25
algo:
  # this run began before the value fit's Fisher-vector products were subsampled (the
  # reference's 10 %); it keeps the whole batch to its end so that its record is one setting
  vf_fvp_fraction: 1.0
