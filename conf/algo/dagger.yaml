# DAgger: the paper's best hyperparameters (ref §6.7).
name: dagger
rounds: 40
rollouts_per_round: 4  # beta-mixed training rollouts per round (one batched env)
epochs: 64             # refit epochs over the aggregate per round (paper)
max_updates_per_round: 2000  # CPU budget: cap on refit minibatches per round (null: no cap)
batch_size: 256
lr: 5.0e-5
hidden: [512, 512, 512]
activation: tanh
obsnorm: none
beta0: 1.0
beta_decay: 0.95
l1: 1.0e-6
l2: 1.0e-4
deterministic_eval: false
smoke:                 # the budget of `experiment=smoke`
  rounds: 2
  rollouts_per_round: 2
  epochs: 2
  max_updates_per_round: 50
