"""DAgger (paper §III-B; ref §6.2).

Each round rolls the current policy out in the training env with beta-mixed actions
a = beta * a_expert + (1 - beta) * a_novice (a convex combination, novice actions sampled from
the acting policy module), through a TorchRL collector. Every visited state is labelled with
the two-stage expert's action (with the env's action noise); the labelled states are
`extend`ed into the aggregate replay buffer, and the policy is refitted on the whole aggregate
(`epochs` shuffled passes, minibatch 256, Adam 5e-5; `budget=cpu` caps the minibatches per
round). beta_i = beta_0 * decay^i. As in the reference, the offline expert dataset only fits
the normaliser.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector

from algorithms.common.base import register
from algorithms.common.data import aggregate_buffer, buffer_state, load_buffer_state
from algorithms.common.gaussian import GaussianImitator, GaussianImitatorConfig
from bimanual.seeding import Purpose


@dataclass
class DAggerConfig(GaussianImitatorConfig):
    name: str = "dagger"
    rounds: int = 40
    rollouts_per_round: int = 16   # beta-mixed training rollouts per round (one batched env)
    epochs: int = 64               # refit epochs over the aggregate per round
    max_updates_per_round: int | None = None  # cap on refit minibatches (budget=cpu sets one)
    batch_size: int = 256
    lr: float = 5.0e-5
    hidden: list[int] = field(default_factory=lambda: [512, 512, 512])
    obsnorm: str = "none"
    beta0: float = 1.0
    beta_decay: float = 0.95
    l1: float = 1.0e-6
    l2: float = 1.0e-4

    def validate(self) -> None:
        super().validate()
        self.need_positive("rounds", "rollouts_per_round", "epochs")
        if self.max_updates_per_round is not None:
            self.need_positive("max_updates_per_round")
        self.need_range("beta0", 0.0, 1.0)
        self.need_range("beta_decay", 0.0, 1.0, lo_open=True)


class BetaMixture(TensorDictModuleBase):
    """The acting policy module, mixed with the expert's label: writes
    beta * expert_action + (1 - beta) * (the policy's action)."""

    in_keys = ["observation", "expert_action"]
    out_keys = ["action"]

    def __init__(self, policy: TensorDictModuleBase, beta: float):
        super().__init__()
        self.policy, self.beta = policy, beta

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        novice = self.policy(td)["action"]
        return td.set("action", self.beta * td["expert_action"] + (1.0 - self.beta) * novice)


@register
class DAgger(GaussianImitator):
    name = "dagger"
    Config = DAggerConfig
    unit = "rounds"
    learns_from_demos = False  # labels come from the expert oracle on visited states

    def __init__(self, cfg: DAggerConfig, ctx):
        super().__init__(cfg, ctx)
        self._build_policy(ctx.dataset.data["observation"])
        self.total_steps = int(cfg.rounds)
        self._env = None
        self._acting = self.policy()
        self.buffer = None  # sized on first use: rounds x rollouts x the env's horizon

    def beta(self, round_index: int) -> float:
        return self.cfg.beta0 * self.cfg.beta_decay ** round_index

    def _ensure_env(self):
        if self._env is None:
            cfg = self.cfg
            self._env = self.ctx.make_env(cfg.rollouts_per_round, expert_labels=True)
            size = cfg.rounds * cfg.rollouts_per_round * self._env.horizon
            self.buffer = aggregate_buffer(size, self.gen)
        return self._env

    def collect(self, round_index: int):
        """One round of beta-mixed rollouts: a flat TensorDict of the visited `observation`s,
        the executed (mixed) `action`s and the expert's label `expert_action` for each state."""
        cfg = self.cfg
        env = self._ensure_env()
        env.reseed(self.ctx.seed_stream(Purpose.COLLECTION, round_index))
        self._acting.reset(cfg.rollouts_per_round, self.ctx.torch_seed(Purpose.COLLECTION, round_index, 1))
        frames = cfg.rollouts_per_round * env.horizon
        collector = Collector(env, BetaMixture(self._acting, self.beta(round_index)),
                              frames_per_batch=frames, total_frames=frames,
                              reset_at_each_iter=True, auto_register_policy_transforms=False)
        batch = next(iter(collector)).reshape(-1)
        collector.shutdown()
        return batch.select("observation", "action", "expert_action")

    def fit(self) -> float:
        """`epochs` shuffled passes over the aggregate (without replacement), capped at
        `max_updates_per_round` minibatches when set (the aggregate grows every round, so
        uncapped refits cost O(rounds^2))."""
        cfg = self.cfg
        n = len(self.buffer)
        per_epoch = -(-n // cfg.batch_size)
        total = min(cfg.epochs * per_epoch, cfg.max_updates_per_round or float("inf"))
        last, updates = float("nan"), 0
        while updates < total:
            epoch = self.buffer.sample(n).to(self.device)  # one permutation of the aggregate
            for batch in epoch.split(cfg.batch_size):
                if updates >= total:
                    break
                last = self.update(batch["observation"], batch["expert_action"])
                updates += 1
                self.ctx.progress(self.step + 0.5 + 0.5 * updates / total)
        return last

    def train_until(self, step: int) -> None:
        self._ensure_env()
        while self.step < step:
            batch = self.collect(self.step)
            self.ctx.progress(self.step + 0.5)
            # the expert's label of every visited state, never the executed mixed action
            self.buffer.extend(batch.select("observation", "expert_action").float())
            nll = self.fit()
            self.step += 1
            self.ctx.log({"train/nll": nll, "train/beta": self.beta(self.step - 1),
                          "train/aggregate": len(self.buffer)}, self.step)

    def state_dict(self) -> dict:
        self._ensure_env()
        return dict(super().state_dict(), buffer=buffer_state(self.buffer, self.gen, with_data=True))

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._ensure_env()
        load_buffer_state(self.buffer, self.gen, state["buffer"])
