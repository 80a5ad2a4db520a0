# @package _global_
# GAIL at the paper's budget: 8000 iterations of 16 rollouts (128 000 rollouts of 1600 steps),
# 200 demos, the default scene. About a day on 2 cores, so it checkpoints every 25 iterations
# (a few minutes) and runs as the campaign `gail_paper`, which carries its checkpoint from
# session to session: `python -m sweeps.campaign run gail_paper --jobs 2`.
defaults:
  - override /budget: paper
demos: 200
checkpoint_every: 25
