# IBC's sensitivity design (paper Table III; the reference implementation's sensitivity phase): k = 12 -> 15 runs (a strength-3
# covering array). Each key of `algo` below is a column: level 0 / level 1. `numeric`: the
# composed value x (1 -+ 0.15), integers rounded, then clipped to [min, max]; `[a, b]`: the two
# options. k = 12 as the reference's, whose IBC has 12 best-value settings: ten are
# settings here (its 150 iterations x 100 fused steps are `iterations`); two are not (the
# Langevin fraction: all our negatives come from Langevin; the replay capacity: minibatches
# come from the whole data set), and their columns go to the chain's initial step and to its
# per-step clip (with the fraction, what decides how far negatives move from uniform; one
# chain length drives training's negatives and acting, as the reference's one count did). Levels at the paper's best
# values (the reference's search space and best values):
lr: numeric                        # 1e-4 -> 8.5e-5 / 1.15e-4
batch_size: numeric                # 512 -> 435 / 589
iterations: numeric                # gradient steps (ref: 150 x 100 fused): 15000 -> 12750 / 17250
depth: numeric                     # ResNet trunk: 4 -> 3 / 5
width: numeric                     # 256 -> 218 / 294
activation: [relu, tanh]           # (best: relu)
dropout:                           # the best is 0, which has no +-15 %: the reference's pair
  zero_levels: [0.0, 0.15]         # [0, 0.15] (its sensitivity phase); from another value, x (1 -+ 0.15)
  min: 0.0
  max: 0.9
counter_examples: numeric          # 32 -> 27 / 37
langevin_steps: numeric            # both chains: 100 -> 85 / 115
inference_samples: numeric         # 512 -> 435 / 589
langevin_step_init: numeric        # 0.1 -> 0.085 / 0.115 (decays to langevin_step_final 1e-5)
langevin_delta_clip: numeric       # 0.1 -> 0.085 / 0.115 (each step's move, per coordinate)
