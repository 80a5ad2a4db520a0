# `python train.py -m hydra/launcher=slurm hydra.launcher.partition=<yours> ...`
# One job per run of the sweep, on a Slurm cluster (submitit). Resources per run.
defaults:
  - submitit_slurm

cpus_per_task: 2
mem_gb: 8
timeout_min: 240
nodes: 1
tasks_per_node: 1
partition: null
array_parallelism: 64
