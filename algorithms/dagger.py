"""DAgger (paper §III-B, with the settings of the authors' reference implementation).

Each round rolls the current policy out in the training env with beta-mixed actions
a = beta * a_expert + (1 - beta) * a_novice (a convex combination, novice actions sampled from
the acting policy module), through a TorchRL collector made once per run: in this process
(`workers: 1`, one batched env) or a `MultiSyncCollector` of `workers` processes, one batched
env each, whose policy copies receive the refitted weights and the round's beta every round
(`update_policy_weights_`) and are reseeded per round. Every visited state is labelled with
the two-stage expert's action (with the env's action noise); the labelled states are
`extend`ed into the aggregate replay buffer, and the policy is refitted on the whole aggregate
(`epochs` shuffled passes, minibatch 256, Adam 5e-5; `budget=cpu` caps the minibatches per
round). beta_i = beta_0 * decay^i. As in the reference, the offline expert dataset only fits
the normaliser.
"""
from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.collectors import Collector

from algorithms.common.base import register
from algorithms.common.collectors import process_collector
from algorithms.common.data import aggregate_buffer, buffer_state, load_buffer_state
from algorithms.common.evaluation import collection_truth
from algorithms.common.gaussian import GaussianImitator
from algorithms.config.dagger import DAggerConfig
from bimanual import seeding
from bimanual.seeding import Purpose


class BetaMixture(TensorDictModuleBase):
    """The acting policy module, mixed with the expert's label: writes
    beta * expert_action + (1 - beta) * (the policy's action). `beta` is a buffer, so a
    collector's weight update carries each round's value to its worker copies."""

    in_keys = ["observation", "expert_action"]
    out_keys = ["action"]

    def __init__(self, policy: TensorDictModuleBase, beta: float):
        super().__init__()
        self.policy = policy
        self.register_buffer("beta", torch.tensor(float(beta)))

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        novice = self.policy(td)["action"]
        return td.set("action", self.beta * td["expert_action"] + (1.0 - self.beta) * novice)


class WorkerNovice(TensorDictModuleBase):
    """The novice as a collector worker's module: the normaliser and Gaussian policy as
    submodules (their weights travel with `update_policy_weights_`), sampling with the
    worker's torch RNG, which the collector reseeds every round."""

    in_keys = ["observation"]
    out_keys = ["action"]

    def __init__(self, norm: nn.Module, net: nn.Module, deterministic: bool):
        super().__init__()
        self.norm, self.net, self.deterministic = norm, net, deterministic

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        obs = td.get("observation").float()
        return td.set("action", self.net.act(self.norm(obs), self.deterministic))


@register
class DAgger(GaussianImitator):
    name = "dagger"
    Config = DAggerConfig
    unit = "rounds"

    def __init__(self, cfg: DAggerConfig, ctx):
        super().__init__(cfg, ctx)
        self._build_policy(ctx.dataset.data["observation"])
        self.total_steps = int(cfg.rounds)
        self._env = self._collector = self._iterator = self._mixture = None
        self._acting = self.acting_policy()
        self.buffer = None  # sized on first use: rounds x rollouts x the env's horizon

    def beta(self, round_index: int) -> float:
        return self.cfg.beta0 * self.cfg.beta_decay ** round_index

    def _ensure_collector(self):
        """The run's collector (made once; workers start once per run, not per round)."""
        if self._collector is None:
            cfg = self.cfg
            per_worker = cfg.rollouts_per_round // cfg.workers
            frames = cfg.rollouts_per_round * self.horizon
            if cfg.workers == 1:
                self._env = self.ctx.make_env(per_worker, expert_labels=True)
                self._mixture = BetaMixture(self._acting, cfg.beta0)
                self._collector = Collector(
                    self._env, self._mixture, frames_per_batch=frames, total_frames=-1,
                    reset_at_each_iter=True, auto_register_policy_transforms=False)
            else:
                on_cpu = self.device.type == "cpu"  # the workers' copy lives on the CPU
                norm, net = ((self.norm, self.net) if on_cpu else
                             (copy.deepcopy(self.norm).cpu(), copy.deepcopy(self.net).cpu()))
                self._mixture = BetaMixture(WorkerNovice(norm, net, self.cfg.deterministic_eval),
                                            cfg.beta0)
                self._collector = process_collector(
                    [self.ctx.env_factory(per_worker, True)] * cfg.workers, self._mixture,
                    frames_per_batch=frames)
            self._iterator = iter(self._collector)
        return self._collector

    def _ensure_buffer(self):
        if self.buffer is None:
            size = self.cfg.rounds * self.cfg.rollouts_per_round * self.horizon
            self.buffer = aggregate_buffer(size, self.gen)
        return self.buffer

    @property
    def horizon(self) -> int:
        return self.ctx.train_horizon

    def collect(self, round_index: int):
        """One round of beta-mixed rollouts: a flat TensorDict of the visited `observation`s,
        the executed (mixed) `action`s and the expert's label `expert_action` for each state."""
        cfg = self.cfg
        collector = self._ensure_collector()
        self._mixture.beta.fill_(self.beta(round_index))
        if cfg.workers == 1:
            self._env.reseed(self.ctx.seed_stream(Purpose.COLLECTION, round_index))
            n = cfg.rollouts_per_round  # rollout i samples from (COLLECTION, (round, 1), i)
            self._acting.reset(n, seeding.rollout_seeds(self.ctx.seed, Purpose.COLLECTION,
                                                        (round_index, 1), n))
        else:
            novice = self._mixture.policy
            if novice.net is not self.net:  # refresh the CPU copy from the trained modules
                novice.norm.load_state_dict(self.norm.state_dict())
                novice.net.load_state_dict(self.net.state_dict())
            collector.update_policy_weights_()
            # workers seed their env, torch and numpy with it (numpy takes 32 bits)
            collector.set_seed(self.ctx.torch_seed(Purpose.COLLECTION, round_index) % 2**32)
        batch = next(self._iterator)
        self.truth = collection_truth(batch.reshape(-1, batch.shape[-1]))
        return batch.reshape(-1).select("observation", "action", "expert_action")

    def close(self) -> None:
        if self._collector is not None:
            self._collector.shutdown()
            self._collector = None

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
        return float(last)

    def train_until(self, step: int) -> None:
        self._ensure_buffer()
        while self.step < step:
            batch = self.collect(self.step)
            self.ctx.progress(self.step + 0.5)
            # the expert's label of every visited state, never the executed mixed action
            self.buffer.extend(batch.select("observation", "expert_action").float())
            nll = self.fit()
            self.step += 1
            self.ctx.log({"train/nll": nll, "train/beta": self.beta(self.step - 1),
                          "train/aggregate": len(self.buffer), **self.truth}, self.step)

    def state_dict(self) -> dict:
        self._ensure_buffer()
        return dict(super().state_dict(), buffer=buffer_state(self.buffer, self.gen, with_data=True))

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._ensure_buffer()
        load_buffer_state(self.buffer, self.gen, state["buffer"])
