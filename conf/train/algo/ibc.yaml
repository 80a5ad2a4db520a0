# Implicit BC: the paper's best hyperparameters, as released
# with the authors' reference implementation.
name: ibc
batch_size: 512
lr: 1.0e-4
lr_decay: 0.99             # lr x lr_decay every lr_decay_steps (continuous)
lr_decay_steps: 100
depth: 4                   # dense layers in the ResNet pre-activation trunk
width: 256
activation: relu
dropout: 0.0
obs_history: 2             # the energy sees [o_{t-1}, o_t]
counter_examples: 32       # Langevin negatives per expert action
langevin_steps: 100        # chain length, for the counter-examples and for acting
langevin_step_init: 0.1
langevin_step_final: 1.0e-5
langevin_power: 2.0        # polynomial decay of the step size
langevin_delta_clip: 0.1   # per-step clip of each action coordinate's move
langevin_noise: 1.0
uniform_margin: 0.05       # sampling box = the data's action range +- 5 %
grad_penalty_weight: 1.0   # 0 disables the penalty
grad_penalty_margin: 1.0
inference_samples: 512
inference_langevin_steps: null  # another acting chain length (experiments); null: langevin_steps
temperature: 1.0           # InfoNCE softmax temperature
log_every: 100
