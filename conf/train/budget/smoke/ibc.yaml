iterations: 20
batch_size: 32
log_every: 10
counter_examples: 4
langevin_steps: 5
inference_samples: 16
