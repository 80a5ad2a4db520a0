# Diffusion Policy: the paper's best hyperparameters, as released
# with the authors' reference implementation.
name: diffusion
batch_size: 512
lr: 1.0e-4
weight_decay: 1.0e-6
warmup_steps: 500
obs_horizon: 4
action_horizon: 4
pred_horizon: 8
down_dims: [256, 512, 1024]
kernel: 5
groups: 8
step_dim: 256
diffusion_steps: 100
beta_schedule: squaredcos_cap_v2
inference: ddpm        # ddpm (all diffusion_steps) | ddim (inference_steps)
inference_steps: 10
ddim_eta: 0.0          # DDIM's step noise: 0 deterministic, 1 stochastic (DDPM's posterior on its steps)
ema_decay: 0.9999
