# The task alone (a noise level and a scene variant), for code that builds an environment
# without a training run: bimanual.load_env_config(level, overrides, scene=...).
defaults:
  - env: zero_noise
  - scene: reference
  - _self_
