"""Behavioural cloning (paper §III-A; ref §6.1).

A Gaussian MLP policy (3 x 512 tanh, state-independent log-std) maximises the likelihood of
the expert's actions: loss = NLL + elastic net on the weights. Minibatches of 128 are drawn
with replacement from the expert transitions; observations are standardised with the expert
data's statistics (`obsnorm: expertdata`) or left raw (`none`). Evaluation samples from the
Gaussian (`deterministic_eval: false`, as the reference) or uses its mean.
"""
from __future__ import annotations

import numpy as np
import torch

from algorithms.common.base import Algorithm, register
from algorithms.common.networks import GaussianPolicy, add_elastic_net_grad_, elastic_net
from algorithms.common.normalizers import Normalizer
from bimanual.seeding import Purpose


class GaussianImitator(Algorithm):
    """Shared by BC and DAgger: the policy family, acting, and the state to checkpoint."""

    def _build_policy(self, cfg, fit_obs: torch.Tensor):
        self.norm = Normalizer(fit_obs.shape[1], cfg.obsnorm).fit(fit_obs)
        self.policy = GaussianPolicy(fit_obs.shape[1], 18, list(cfg.hidden), cfg.activation)
        self.opt = torch.optim.Adam(self.policy.parameters(), lr=cfg.lr)
        self.gen = self.ctx.torch_generator(Purpose.MINIBATCH)
        self.eval_gen = self.ctx.torch_generator(Purpose.POLICY_SAMPLING)  # reseeded per evaluation

    def update(self, obs: torch.Tensor, act: torch.Tensor) -> float:
        """One Adam step on NLL + elastic net; returns the NLL."""
        nll = self.policy.nll(self.norm(obs), act)
        self.opt.zero_grad(set_to_none=True)
        nll.backward()
        add_elastic_net_grad_(self.policy, self.cfg.l1, self.cfg.l2)
        self.opt.step()
        return float(nll.detach())

    def reset_policy(self, n: int, seed: int = 0) -> None:
        self.eval_gen.manual_seed(seed)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        o = self.norm(torch.as_tensor(obs, dtype=torch.float32))
        return self.policy.act(o, self.cfg.deterministic_eval, self.eval_gen).numpy()

    def state_dict(self) -> dict:
        return {"step": self.step, "policy": self.policy.state_dict(), "norm": self.norm.state_dict(),
                "opt": self.opt.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.policy.load_state_dict(state["policy"])
        self.norm.load_state_dict(state["norm"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])


@register
class BC(GaussianImitator):
    name = "bc"

    def __init__(self, cfg, ctx):
        super().__init__(cfg, ctx)
        data = ctx.dataset.data
        self.obs = data["observation"].clone().float()
        self.act_data = data["action"].clone().float()
        self._build_policy(cfg, self.obs)
        self.total_steps = int(cfg.iterations)

    def train_until(self, step: int) -> None:
        cfg = self.cfg
        n = len(self.obs)
        while self.step < step:
            idx = torch.randint(n, (cfg.batch_size,), generator=self.gen)
            nll = self.update(self.obs[idx], self.act_data[idx])
            self.step += 1
            self.ctx.progress(self.step)
            if self.step % cfg.log_every == 0:
                penalty = float(elastic_net(self.policy, cfg.l1, cfg.l2))
                self.ctx.log({"train/nll": nll, "train/loss": nll + penalty,
                              "train/log_std": float(self.policy.log_std.detach().mean())}, self.step)
