"""GAIL's settings: the schema (types, one-line descriptions, `validate()`),
torch-free so that a command line is checked before torch loads. The values live in
conf/train/algo/gail.yaml and conf/train/budget/<budget>/gail.yaml."""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from algorithms.config import ACTIVATIONS, AlgoConfig, AlgoConfigError, config_for, setting


@config_for("gail")
@dataclass
class GAILConfig(AlgoConfig):
    iterations: int = setting("collect / discriminator / TRPO iterations", length=True)
    rollouts_per_iteration: int = setting("stochastic rollouts of the training env per iteration")
    workers: int = setting("collector processes, one batched env each")
    policy_hidden: list[int] = setting("widths of the policy MLP's hidden layers")
    policy_activation: str = setting("policy hidden-layer activation")
    obsnorm: str = setting("expertdata (then updated with policy batches) | none")
    deterministic_eval: bool = setting("evaluate with the mean action (true) or sample it")
    max_kl: float = setting("TRPO trust region: mean KL between old and new policy")
    damping: float = setting("damping added to the Fisher-vector products")
    cg_iters: int = setting("conjugate-gradient iterations per TRPO step")
    fvp_fraction: float = setting("share of the batch the Fisher-vector products use")
    policy_entropy: float = setting("reward bonus -policy_entropy * log pi(a|s)")
    gamma: float = setting("discount factor of the learned reward")
    lam: float = setting("lambda of generalised advantage estimation")
    vf_hidden: list[int] = setting("widths of the value MLP's hidden layers")
    vf_activation: str = setting("value hidden-layer activation")
    vf_max_kl: float = setting("value fit's trust region: half the mean squared change")
    vf_damping: float = setting("damping of the value fit's trust-region solve")
    vf_fvp_fraction: float = setting("share of the batch the value fit's Fisher-vector "
                                     "products use")
    disc_hidden: list[int] = setting("widths of the discriminator's hidden layers")
    disc_activation: str = setting("discriminator hidden-layer activation")
    disc_lr: float = setting("discriminator Adam learning rate")
    disc_entropy: float = setting("entropy bonus of the discriminator's logits")
    disc_steps: int = setting("discriminator updates per iteration")
    # runs made before the value fit's Fisher was subsampled used the whole batch
    added_settings: ClassVar[dict] = {"vf_fvp_fraction": 1.0}

    def validate(self) -> None:
        self.need_positive("iterations", "rollouts_per_iteration", "workers", "policy_hidden",
                           "vf_hidden", "disc_hidden", "max_kl", "vf_max_kl", "cg_iters",
                           "disc_lr", "disc_steps")
        self.need_range("gamma", 0.0, 1.0, lo_open=True)
        self.need_range("lam", 0.0, 1.0, lo_open=True)
        self.need_range("fvp_fraction", 0.0, 1.0, lo_open=True)
        self.need_range("vf_fvp_fraction", 0.0, 1.0, lo_open=True)
        for k in ("policy_activation", "vf_activation", "disc_activation"):
            self.need_choice(k, list(ACTIVATIONS))
        self.need_choice("obsnorm", ("expertdata", "none"))
        for k in ("damping", "vf_damping", "policy_entropy", "disc_entropy"):
            if getattr(self, k) < 0:
                raise AlgoConfigError(f"algo.{k}={getattr(self, k)} must be >= 0")
        if self.rollouts_per_iteration % self.workers:
            raise AlgoConfigError(
                f"algo.rollouts_per_iteration={self.rollouts_per_iteration} must be a multiple of "
                f"algo.workers={self.workers} (each process steps the same number of rollouts)")
