# IBC at budget=cpu with one chain length for its counter-examples and for acting:
#   python -m sweeps.campaign plan ibc_cpu
#   python -m sweeps.campaign run ibc_cpu --jobs 1
# First two probes on seed 0 at a quarter of the steps, to choose the chain (50 steps at batch
# 128, or the paper's 100 at batch 64: the same cost per step within 15 %); then the
# campaign's IBC records (zero noise seeds 0-2, high noise seed 0) at budget=cpu, which
# replace the records made with 20-step training chains and 50-step acting ones.
experiment: evidence_cpu
records: results/cpu
checkpoints: results/checkpoints/ibc_cpu
runs_root: outputs/runs
groups:
  - {algo: [ibc], env: [zero_noise], seed: [0], overrides: [algo.iterations=1500, eval.num_evals=3], estimate_h: 1.2}
  - {algo: [ibc], env: [zero_noise], seed: [0], overrides: [algo.iterations=1500, eval.num_evals=3, algo.langevin_steps=100, algo.batch_size=64], estimate_h: 1.4}
  # the records, once the probes have chosen budget=cpu's chain (added with that choice):
  # zero noise seeds 0-2, high noise seed 0
cores: {ibc: 1}
estimate_h: {ibc: 3.3}
save_every_min: 15
carry_max_mb: 50
