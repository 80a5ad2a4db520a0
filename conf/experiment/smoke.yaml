# @package _global_
# Check an install end to end in about a minute: 2 demos, short episodes, 2 evaluations of
# 2 rollouts, a tiny training budget. Its data lives apart from the real datasets.
demos: 2
run_tag: smoke
data:
  root: data/smoke/datasets
  originals: data/smoke/original
  generate_n: 2
  workers: 1
eval:
  num_evals: 2
  rollouts: 2
  horizon: 150
  train_horizon: 100
logger:
  backends: [csv]
smoke: true   # train.py applies each algorithm's own `smoke:` budget
