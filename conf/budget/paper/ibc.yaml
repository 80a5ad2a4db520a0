iterations: 15000            # gradient steps of batch 512 (ref §6.4: 150 x 100)
counter_examples: 32
langevin_steps: 100
inference_samples: 512
inference_langevin_steps: 100
