"""DAgger (paper §III-B; ref §6.2).

Each round rolls the current policy out in the training env with beta-mixed actions
a = beta * a_expert + (1 - beta) * a_novice (a convex combination, novice actions sampled),
through a TorchRL collector. Every visited state is labelled with the two-stage expert's
action (with the env's action noise); the labelled states join the aggregate, and the policy
is refitted on the whole aggregate (64 epochs, minibatch 256, Adam 5e-5; on CPU capped at
`max_updates_per_round` minibatches). beta_i = beta_0 * decay^i. As in the reference, the
offline expert dataset only fits the normaliser.
"""
from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector

from algorithms.bc import GaussianImitator
from algorithms.common.base import register
from bimanual.seeding import Purpose


class _BetaMixture(nn.Module):
    def __init__(self, algo: "DAgger", beta: float):
        super().__init__()
        self.algo, self.beta = algo, beta

    @torch.no_grad()
    def forward(self, obs: torch.Tensor, expert_action: torch.Tensor) -> torch.Tensor:
        novice = self.algo.policy.act(self.algo.norm(obs), False, self.algo.gen)
        return self.beta * expert_action + (1.0 - self.beta) * novice


@register
class DAgger(GaussianImitator):
    name = "dagger"

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        self._build_policy(cfg, ctx.dataset.data["observation"].float())
        self.total_steps = int(cfg.rounds)
        self.agg_obs = torch.zeros(0, 36)
        self.agg_act = torch.zeros(0, 18)
        self._env = None

    def beta(self, round_index: int) -> float:
        return self.cfg.beta0 * self.cfg.beta_decay ** round_index

    def collect(self, round_index: int):
        """One round of beta-mixed rollouts: a flat TensorDict of the visited `observation`s,
        the executed (mixed) `action`s and the expert's label `expert_action` for each state."""
        cfg = self.cfg
        if self._env is None:
            self._env = self.ctx.make_train_env(cfg.rollouts_per_round)
        self._env.reseed(self.ctx.seed_stream(Purpose.COLLECTION, round_index))
        horizon = self._env.horizon
        module = TensorDictModule(_BetaMixture(self, self.beta(round_index)),
                                  in_keys=["observation", "expert_action"], out_keys=["action"])
        frames = cfg.rollouts_per_round * horizon
        collector = Collector(self._env, module, frames_per_batch=frames, total_frames=frames,
                              reset_at_each_iter=True, auto_register_policy_transforms=False)
        batch = next(iter(collector)).reshape(-1)
        collector.shutdown()
        return batch.select("observation", "action", "expert_action")

    def fit(self) -> float:
        """`epochs` shuffled passes over the aggregate, capped at `max_updates_per_round`
        minibatches when set (the aggregate grows every round, so uncapped refits cost
        O(rounds^2): `budget=cpu` caps them)."""
        cfg = self.cfg
        n = len(self.agg_obs)
        per_epoch = -(-n // cfg.batch_size)
        total = min(cfg.epochs * per_epoch, cfg.max_updates_per_round or float("inf"))
        last, updates = float("nan"), 0
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.gen)
            for start in range(0, n, cfg.batch_size):
                if updates >= total:
                    return last
                idx = perm[start:start + cfg.batch_size]
                last = self.update(self.agg_obs[idx], self.agg_act[idx])
                updates += 1
                self.ctx.progress(self.step + 0.5 + 0.5 * updates / total)
        return last

    def train_until(self, step: int) -> None:
        while self.step < step:
            batch = self.collect(self.step)
            self.ctx.progress(self.step + 0.5)
            # the expert's label of every visited state, never the executed mixed action
            self.agg_obs = torch.cat([self.agg_obs, batch["observation"].float()])
            self.agg_act = torch.cat([self.agg_act, batch["expert_action"].float()])
            nll = self.fit()
            self.step += 1
            self.ctx.log({"train/nll": nll, "train/beta": self.beta(self.step - 1),
                          "train/aggregate": len(self.agg_obs)}, self.step)

    def state_dict(self) -> dict:
        return dict(super().state_dict(), agg_obs=self.agg_obs, agg_act=self.agg_act)

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.agg_obs, self.agg_act = state["agg_obs"], state["agg_act"]
