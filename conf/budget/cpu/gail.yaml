iterations: 300              # 1/27 of the paper's 8000 iterations
rollouts_per_iteration: 8    # half the paper's 16 rollouts per iteration
