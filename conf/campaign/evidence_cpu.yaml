# The six-algorithm comparison on CPU, 200 demos, the default scene, seeds 0-2:
#   python -m sweeps.campaign plan evidence_cpu        # what is done, what is left
#   python -m sweeps.campaign run evidence_cpu --jobs 2
# Every run is `python train.py experiment=evidence_cpu algo=<a> env=<level> seed=<s>`.
# Reduced budgets (budget=cpu), never the paper's setting; the report names the budget.
experiment: evidence_cpu
records: results/cpu               # finished runs' records (sweeps.records), committed
checkpoints: results/checkpoints/evidence_cpu   # unfinished runs' checkpoints, committed
runs_root: outputs/runs
# in priority order: a budget's first run (seed 0, zero noise) before the rest, then every
# cell at seed 0, then seeds 1-2, so a campaign cut short still covers them all; within seeds
# 1-2 the short runs and those whose checkpoints are too large to carry (Diffusion's 95 MB,
# DAgger's 64 MB and more: its aggregate) come before the long, carried ones (GAIL's long
# variant, IBC)
groups:
  - {algo: [act, diffusion], env: [zero_noise], seed: [0]}
  - {algo: [bc, dagger, act, diffusion, gail, ibc], env: [zero_noise, high_noise], seed: [0]}
  - {algo: [bc, dagger, act, diffusion], env: [zero_noise], seed: [1, 2]}
  - {algo: [diffusion, bc, act], env: [high_noise], seed: [1, 2]}
  - {algo: [gail], env: [zero_noise], seed: [1, 2]}
  - {algo: [dagger], env: [high_noise], seed: [1, 2]}
  # GAIL's curve past its budget, to project what success would need: 5x the iterations
  # (1000 x 8 rollouts, 1/16 of the paper's 128 000 rollouts), a variant with its own records
  - {algo: [gail], env: [zero_noise], seed: [0], overrides: [algo.iterations=1000], estimate_h: 2.7}
  - {algo: [ibc], env: [zero_noise], seed: [1, 2]}
  # IBC and GAIL at high noise take seed 0 only (the time is not there; the table says so)
cores: {gail: 2}                   # GAIL's two collector processes
# wall hours per run on one core, used until a run of the algorithm has been measured
estimate_h: {bc: 0.15, dagger: 0.6, act: 1.0, diffusion: 1.0, gail: 0.65, ibc: 2.5}
save_every_min: 15                 # carry unfinished runs' checkpoints this often
carry_max_mb: 50                   # larger checkpoints stay behind
