# GAIL with TRPO: the paper's best hyperparameters, as released
# with the authors' reference implementation.
name: gail
rollouts_per_iteration: 16   # stochastic rollouts of the 1600-step training env per iteration
workers: 2                   # collector processes, one batched env each (16+ on a cluster node)
policy_hidden: [256, 256]
policy_activation: tanh
obsnorm: expertdata          # expertdata (then updated with policy batches) | none
deterministic_eval: true
max_kl: 0.01
damping: 0.3
cg_iters: 10
fvp_fraction: 0.1            # Fisher-vector products on this share of the batch
policy_entropy: 0.001        # reward bonus -policy_entropy * log pi(a|s)
gamma: 0.995
lam: 0.99
vf_hidden: [128, 128]
vf_activation: relu
vf_max_kl: 0.01              # trust region of the value fit: half the mean squared change of predictions
vf_damping: 0.1
vf_fvp_fraction: 0.1         # the value fit's Fisher-vector products on this share of the batch (1.0: about 2x the update's time)
disc_hidden: [256, 256]
disc_activation: relu
disc_lr: 5.0e-5
disc_entropy: 0.001
disc_steps: 1
