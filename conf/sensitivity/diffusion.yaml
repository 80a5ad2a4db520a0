# Diffusion Policy's sensitivity design (paper Table III; the reference implementation's sensitivity phase): k = 5 -> 10 runs (a
# strength-3 covering array). Each key of `algo` below is a column: level 0 / level 1.
# `numeric`: the composed value x (1 -+ 0.15), integers rounded. The reference's search space.
# Levels at the paper's best values (budget=cpu's batch 128 gives 109 / 147):
batch_size: numeric          # 512 -> 435 / 589
diffusion_steps: numeric     # DDPM train (and DDPM inference) steps: 100 -> 85 / 115
lr: numeric                  # 1e-4 -> 8.5e-5 / 1.15e-4
weight_decay: numeric        # 1e-6 -> 8.5e-7 / 1.15e-6
warmup_steps: numeric        # 500 -> 425 / 575
