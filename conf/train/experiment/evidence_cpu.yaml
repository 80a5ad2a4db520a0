# @package _global_
# One run of the six-algorithm comparison on CPU: budget=cpu, 200 demos, the default scene.
# `python train.py experiment=evidence_cpu algo=act env=high_noise seed=1`; the whole campaign
# (which runs, their state, a resumable runner): `python -m sweeps.campaign plan evidence_cpu`.
# Never the paper's setting: its budget is named in every table.
defaults:
  - override /budget: cpu
demos: 200
