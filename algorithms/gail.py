"""Generative Adversarial Imitation Learning with TRPO (paper §III-D; settings of the
authors' reference implementation).

Each iteration:
1. **Collect** about 16 stochastic rollouts of the 1600-step training env with a TorchRL
   `MultiSyncCollector`: `workers` processes, one batched env each. The collector is reseeded
   every iteration from the run's COLLECTION stream (envs and each worker's torch RNG), so an
   iteration's data is a pure function of (seed, iteration, weights).
2. **Reward**: r = log sigmoid(D(s, a)) - policy_entropy * log pi(a | s) (the reference's
   `favor_zero_expert_reward`: 0 for expert-like pairs, -> -inf otherwise, plus the entropy
   bonus). The env's own reward is never used.
3. **No termination bias.** r < 0 on every step, so ending early would pay. A success ends the
   episode (as the reference's `cuts_off_on_success`). A divergence is an absorbing state
   that keeps the batch's worst learned reward r_min for every step left to the horizon: its
   last reward gets r_min * sum_{k=1..H-t} gamma^k and no bootstrap. A time limit or the end
   of a collection batch is a truncation: GAE bootstraps through it with V(s').
4. **Advantages** by TorchRL's `GAE(gamma 0.995, lambda 0.99)` with the value net
   V(s, t) = 2 x 128 relu on [standardised obs, t / horizon] (standardised targets), then
   standardised.
5. **Policy**: one TRPO step (max KL 0.01, a trial rejected above 2 x max KL, CG damping 0.3,
   Fisher products on 10 %); then the
   observation standardiser absorbs the batch (expertdata init, updated with every batch).
6. **Value**: one trust-region regression step toward the GAE value targets: half the mean
   squared change of the (standardised) predictions, the KL between unit-variance Gaussian
   predictives, at most `vf_max_kl` 0.01; CG damping 0.1.
7. **Discriminator** D(s, a): 2 x 256 relu on standardised [obs, action], zero-initialised
   logit; expert label 1, policy 0, class-balanced; loss = sigmoid cross-entropy -
   disc_entropy * Bernoulli entropy; one Adam step on the whole batch against as many expert
   transitions drawn with replacement from the expert replay buffer.

TorchRL's `GAILLoss` is not used: it trains the discriminator with a gradient penalty and no
entropy term and has no class balancing or running input standardiser, which the reference's
discriminator has.
"""
from __future__ import annotations

import functools
import time

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn

from algorithms.common.base import Algorithm, register
from algorithms.common.collectors import process_collector
from algorithms.common.data import buffer_state, load_buffer_state, transition_buffer
from algorithms.common.evaluation import collection_truth
from algorithms.common.gaussian import gaussian_action, gaussian_modes
from algorithms.common.networks import GaussianMLP, mlp
from algorithms.common.normalizers import RunningNorm
from algorithms.common.policy import ActingPolicy, in_blocks
from algorithms.common.trpo import TRPO, TrustRegionRegressor
from algorithms.common.validation import mean_action_nll
from algorithms.config.gail import GAILConfig
from bimanual.seeding import Purpose, RolloutStreams


# ------------------------------------------------------------------------------ networks
class GaussianActor(TensorDictModuleBase):
    """The policy as the collectors' module: standardised observation -> Gaussian MLP; samples
    with the process's torch RNG (each collector worker is seeded per iteration)."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str):
        super().__init__()
        self.norm = RunningNorm(obs_dim)
        self.net = GaussianMLP(obs_dim, act_dim, hidden, activation)

    def dist(self, obs: torch.Tensor) -> torch.distributions.Normal:
        return self.net.distribution(self.norm(obs))

    def mean(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net.net(self.norm(obs))

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation")
        mean = self.mean(obs)
        return td.set("action", mean + torch.randn_like(mean) * self.net.log_std.exp())


class Discriminator(nn.Module):
    """Logit of "expert" for a standardised (observation, action) pair."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str):
        super().__init__()
        self.norm = RunningNorm(obs_dim + act_dim)
        self.net = mlp(obs_dim + act_dim, 1, hidden, activation)
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(self.norm(torch.cat([obs, act], -1))).squeeze(-1)


def discriminator_loss(logits_expert: torch.Tensor, logits_policy: torch.Tensor,
                       entropy_weight: float) -> torch.Tensor:
    """Class-balanced sigmoid cross-entropy (expert 1, policy 0) minus entropy_weight x the
    mean Bernoulli entropy of the predictions."""
    bce = nn.functional.binary_cross_entropy_with_logits
    ce = 0.5 * (bce(logits_expert, torch.ones_like(logits_expert))
                + bce(logits_policy, torch.zeros_like(logits_policy)))
    logits = torch.cat([logits_expert, logits_policy])
    p = torch.sigmoid(logits)
    entropy = -(p * nn.functional.logsigmoid(logits) + (1 - p) * nn.functional.logsigmoid(-logits))
    return ce - entropy_weight * entropy.mean()


class ValueNet(nn.Module):
    """V(s, t) on [standardised obs, t / horizon]; the MLP predicts standardised targets."""

    def __init__(self, obs_norm: RunningNorm, obs_dim: int, hidden: list[int], activation: str,
                 horizon: int):
        super().__init__()
        self.obs_norm = obs_norm  # the policy's standardiser (shared)
        self.net = mlp(obs_dim + 1, 1, hidden, activation)
        self.target_norm = RunningNorm(1)
        self.horizon = horizon

    def features(self, obs: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return torch.cat([self.obs_norm(obs), t.float().reshape(*obs.shape[:-1], 1) / self.horizon], -1)

    def forward(self, obs: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return self.target_norm.inverse(self.net(self.features(obs, t)))


def absorbing_charge(r_min: float, steps_left: torch.Tensor, gamma: float) -> torch.Tensor:
    """Discounted value of r_min kept for `steps_left` more steps: r_min sum_{k=1..m} gamma^k."""
    m = steps_left.double().clamp_min(0)
    return (r_min * gamma * (1 - gamma ** m) / (1 - gamma)).to(torch.float32)


def learned_rewards(disc: Discriminator, actor: GaussianActor, obs, act, unstable, step_next,
                    horizon: int, cfg: GAILConfig) -> tuple[torch.Tensor, dict]:
    """Per-step learned reward with the absorbing-state charge on diverged steps."""
    with torch.no_grad():
        r = nn.functional.logsigmoid(disc(obs, act))
        if cfg.policy_entropy:
            r = r - cfg.policy_entropy * actor.dist(obs).log_prob(act).sum(-1)
        r_min = float(r.min())
        charge = absorbing_charge(r_min, horizon - step_next, cfg.gamma)
        r = torch.where(unstable, r + charge, r)
    return r, {"reward_min": r_min}


def _counted_env(factory):
    """The training env with its step count (the value net's t input), counted by the env
    itself as TorchRL's `StepCounter` counts (`make_env(step_count=True)`)."""
    return factory(step_count=True)


# ----------------------------------------------------------------------------- algorithm
@register
class GAIL(Algorithm):
    name = "gail"
    Config = GAILConfig
    unit = "iterations"

    def __init__(self, cfg: GAILConfig, ctx):
        super().__init__(cfg, ctx)
        from torchrl.objectives.value import GAE

        data = ctx.dataset.data
        obs, act = data["observation"].float(), data["action"].float()
        dev = self.device
        self.actor = GaussianActor(ctx.obs_dim, ctx.act_dim, list(cfg.policy_hidden),
                                   cfg.policy_activation)
        if cfg.obsnorm == "expertdata":
            self.actor.norm.fit(obs)
        else:  # identity: a standardiser that never updates
            self.actor.norm.count.fill_(1.0)
            self.actor.norm.m2.fill_(1.0)
        self.actor.to(dev)
        self.value = ValueNet(self.actor.norm, ctx.obs_dim, list(cfg.vf_hidden), cfg.vf_activation,
                              ctx.train_horizon).to(dev)
        self.disc = Discriminator(ctx.obs_dim, ctx.act_dim, list(cfg.disc_hidden),
                                  cfg.disc_activation).to(dev)
        self.disc_opt = torch.optim.Adam(self.disc.parameters(), lr=cfg.disc_lr)
        self.gen = ctx.torch_generator(Purpose.MINIBATCH)
        self.expert = transition_buffer(data, ["observation", "action"], self.gen, replacement=True)
        self.trpo = TRPO(list(self.actor.net.parameters()), self.actor.dist, max_kl=cfg.max_kl,
                         damping=cfg.damping, cg_iters=cfg.cg_iters, fvp_fraction=cfg.fvp_fraction,
                         generator=self.gen)
        self.vf_fit = TrustRegionRegressor(self.value.net, max_change=cfg.vf_max_kl,
                                           damping=cfg.vf_damping, cg_iters=cfg.cg_iters,
                                           fvp_fraction=cfg.vf_fvp_fraction, generator=self.gen)
        value_module = TensorDictModule(self.value, in_keys=["observation", "step_count"],
                                        out_keys=["state_value"])
        self.gae = GAE(gamma=cfg.gamma, lmbda=cfg.lam, value_network=value_module,
                       average_gae=False)
        self.total_steps = int(cfg.iterations)
        self.horizon = ctx.train_horizon
        self._collector = None
        self._iterator = None

    # -------------------------------------------------------------------- collection
    def _ensure_collector(self):
        if self._collector is None:
            cfg = self.cfg
            per_worker = cfg.rollouts_per_iteration // cfg.workers
            factory = functools.partial(_counted_env, self.ctx.env_factory(per_worker, False))
            self._collector = process_collector(
                [factory] * cfg.workers, self._cpu_actor(),
                frames_per_batch=cfg.rollouts_per_iteration * self.horizon)
            self._iterator = iter(self._collector)
        return self._collector

    def _cpu_actor(self) -> GaussianActor:
        """The collectors' copy of the policy lives on the CPU (the simulation's device)."""
        if self.device.type == "cpu":
            return self.actor
        if getattr(self, "_actor_cpu", None) is None:
            import copy
            self._actor_cpu = copy.deepcopy(self.actor).cpu()
        self._actor_cpu.load_state_dict(self.actor.state_dict())
        return self._actor_cpu

    def collect(self, iteration: int) -> TensorDictBase:
        """One iteration's rollouts as a (rollouts, horizon) TensorDict."""
        col = self._ensure_collector()
        self._cpu_actor()
        col.update_policy_weights_()
        # workers also seed numpy's legacy RNG with it, which takes 32 bits
        col.set_seed(self.ctx.torch_seed(Purpose.COLLECTION, iteration) % 2**32)
        t0 = time.perf_counter()
        batch = next(self._iterator)
        self.collect_wall = time.perf_counter() - t0
        return batch.reshape(-1, batch.shape[-1])

    # ---------------------------------------------------------------------- training
    def iteration(self, batch: TensorDictBase) -> dict:
        cfg = self.cfg
        batch = batch.to(self.device)
        truth = collection_truth(batch)  # before the learned reward replaces the env's
        obs, act = batch["observation"], batch["action"]
        unstable = batch["next", "unstable"].squeeze(-1)
        r, info = learned_rewards(self.disc, self.actor, obs, act, unstable,
                                  batch["next", "step_count"].squeeze(-1), self.horizon, cfg)
        batch.set(("next", "reward"), r.unsqueeze(-1))
        with torch.no_grad():
            self.gae(batch)
        flat = batch.reshape(-1)
        adv = flat["advantage"].squeeze(-1)
        adv = (adv - adv.mean()) / adv.std().clamp_min(1e-8)
        stats = self.trpo.step(flat["observation"], flat["action"], adv)
        if cfg.obsnorm == "expertdata":
            self.actor.norm.update(flat["observation"])
        targets = flat["value_target"].reshape(-1, 1)
        self.value.target_norm.update(targets)
        x = self.value.features(flat["observation"], flat["step_count"])
        vf = self.vf_fit.fit(x, self.value.target_norm(targets))
        d = self.fit_discriminator(flat["observation"], flat["action"])
        return {"train/kl": stats["kl"], "train/surrogate": stats["surrogate_after"],
                "train/trpo_accepted": float(stats["accepted"]), "train/vf_mse": vf["mse_after"],
                "train/reward_mean": float(r.mean()), "train/reward_min": info["reward_min"],
                "train/log_std_mean": float(self.actor.net.log_std.detach().mean()),
                "train/unstable": float(unstable.sum()), **d, **truth}

    def fit_discriminator(self, obs: torch.Tensor, act: torch.Tensor) -> dict:
        n = len(obs)
        expert = self.expert.sample(n).to(self.device)
        self.disc.norm.update(torch.cat([torch.cat([obs, act], -1),
                                         torch.cat([expert["observation"], expert["action"]], -1)]))
        for _ in range(self.cfg.disc_steps):
            le, lp = self.disc(expert["observation"], expert["action"]), self.disc(obs, act)
            loss = discriminator_loss(le, lp, self.cfg.disc_entropy)
            self.disc_opt.zero_grad(set_to_none=True)
            loss.backward()
            self.disc_opt.step()
        return {"train/disc_loss": float(loss.detach()),
                "train/disc_expert_acc": float((le > 0).float().mean()),
                "train/disc_policy_acc": float((lp < 0).float().mean())}

    def train_until(self, step: int) -> None:
        while self.step < step:
            batch = self.collect(self.step)
            self.ctx.progress(self.step + 0.5)
            metrics = self.iteration(batch)
            self.step += 1
            steps = batch.numel()
            metrics.update({"collect/env_steps_per_s": steps / self.collect_wall,
                            "collect/env_steps_per_s_per_process":
                                steps / self.collect_wall / self.cfg.workers})
            self.ctx.log(metrics, self.step)
            self.ctx.progress(self.step)

    # ---------------------------------------------------------------------- acting
    def _act(self, obs: torch.Tensor, streams: RolloutStreams, mode: str | None) -> torch.Tensor:
        mean = in_blocks(self.actor.mean, self.ctx.policy_block, obs)
        return gaussian_action(mean, self.actor.net.log_std, streams,
                               mode or self.action_modes()[0])

    def heldout(self, data, rows, streams, generator) -> dict:
        """The policy's NLL of the expert's held-out actions, its mean action there, and the
        discriminator's accuracy on those expert pairs (an expert pair scored D > 0)."""
        obs = data["observation"][rows].float().to(self.device)
        act = data["action"][rows].float().to(self.device)
        return {"loss": float(self.actor.net.nll(self.actor.norm(obs), act)),
                "baseline_loss": mean_action_nll(act, self.ctx.dataset.data["action"]),
                "pred": self.actor.mean(obs), "target": act,
                "disc_expert_acc": float((self.disc(obs, act) > 0).float().mean()),
                "log_std_mean": float(self.actor.net.log_std.mean())}

    def action_modes(self) -> tuple[str, ...]:
        return gaussian_modes(self.cfg.deterministic_eval)

    def acting_policy(self, mode: str | None = None) -> ActingPolicy:
        acting = ActingPolicy(lambda obs: self._act(obs, acting.streams, mode), self.device)
        return acting

    # ---------------------------------------------------------------------- state
    def acting_modules(self) -> dict:
        return {"actor": self.actor}

    def state_dict(self) -> dict:
        return {"step": self.step, "actor": self.actor.state_dict(),
                "value": self.value.state_dict(), "disc": self.disc.state_dict(),
                "disc_opt": self.disc_opt.state_dict(),
                "expert": buffer_state(self.expert, self.gen)}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.actor.load_state_dict(state["actor"])
        self.value.load_state_dict(state["value"])
        self.disc.load_state_dict(state["disc"])
        self.disc_opt.load_state_dict(state["disc_opt"])
        load_buffer_state(self.expert, self.gen, state["expert"])

    def close(self) -> None:
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = self._iterator = None

