# BC at the paper's budget, 200 demos: the reference scene's seeds 0-4 (the physics check:
# at least 90 % at the best evaluation) and the realistic scene's seeds 0-2.
#   python -m sweeps.campaign plan paper_bc
#   python -m sweeps.campaign run paper_bc --jobs 2
experiment: paper
records: results/paper
checkpoints: results/checkpoints/paper_bc
runs_root: outputs/runs
groups:
  - {algo: [bc], env: [zero_noise], seed: [0, 1, 2, 3, 4]}
  - {algo: [bc], env: [zero_noise], seed: [0, 1, 2], overrides: [scene=realistic]}
estimate_h: {bc: 0.5}              # 26-43 min per run measured, one core each
save_every_min: 15
carry_max_mb: 50
