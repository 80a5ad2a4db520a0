# GAIL at the paper's budget (zero noise, 200 demos, seed 0): does it insert when trained as
# long as the paper trains it?
#   python -m sweeps.campaign plan gail_paper
#   python -m sweeps.campaign run gail_paper --jobs 2
# The run checkpoints every 25 iterations (experiment=gail_paper); the runner carries the
# checkpoint into `checkpoints` every save_every_min, so a session's end costs minutes.
experiment: gail_paper
records: results/paper
checkpoints: results/checkpoints/gail_paper
runs_root: outputs/runs
groups:
  - {algo: [gail], env: [zero_noise], seed: [0]}
cores: {gail: 2}                   # GAIL's two collector processes
estimate_h: {gail: 24}             # 16 x the 1000-iteration run's 88 min (8 rollouts each)
save_every_min: 15
carry_max_mb: 50
