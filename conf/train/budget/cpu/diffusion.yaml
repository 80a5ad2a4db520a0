epochs: 40
batch_size: 128              # a quarter of the paper's batch (the smallest of its search grid)
max_batches_per_epoch: 160   # 6400 gradient steps in all, a few % of each epoch's windows
down_dims: [64, 128, 256]    # a U-Net 1/16 the size of the paper's [256, 512, 1024]
lr: 3.0e-4                   # 3x the largest of the paper's grid: at 1e-4 8000 steps act at 0 %
inference: ddim              # DDIM-10 instead of DDPM-100 at evaluation, 10x cheaper,
ddim_eta: 1.0                # stochastic: deterministic DDIM is 3-5x less accurate on held-out windows
