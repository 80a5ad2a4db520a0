# One chain length for the counter-examples and for acting, as the paper's (100 for both);
# chosen by measuring on seed 0 (campaign ibc_cpu's probes; docs/results.md). One core of
# this 2-core machine, alone: 1.6 s per step at these settings (the paper's take 25 s), so
# 6000 steps ~ 2.7 h; 16 samples x 50 steps per decision ~ 3.5 min per evaluation.
iterations: 6000             # 40 % of the paper's 15 000 steps
batch_size: 128              # a quarter of the paper's 512
counter_examples: 16         # half the paper's 32 (the code's low value; the paper lists 8, 16, 32)
langevin_steps: 50           # half the paper's 100 (its search space's low value), both chains
inference_samples: 16        # 1/32 of the paper's 512 samples per decision
