epochs: 50
batch_size: 128              # a quarter of the paper's batch (the smallest of its search grid)
max_batches_per_epoch: 160   # 8000 gradient steps in all, a few % of each epoch's windows
down_dims: [64, 128, 256]    # a U-Net 1/16 the size of the paper's [256, 512, 1024]
inference: ddim              # DDIM-10 instead of DDPM-100 at evaluation
