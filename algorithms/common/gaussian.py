"""The Gaussian MLP imitator shared by BC and DAgger (paper §III-A/B; settings of
the authors' reference implementation).

Policy: an MLP mean (tanh, zero-initialised output layer) with a state-independent learned
log-std. One update: Adam on the NLL of the target actions, plus the elastic net applied as
its (sub)gradient on the weight matrices. Observations are standardised with the expert
data's statistics (`obsnorm: expertdata`) or left raw (`none`). The acting policy samples from
the Gaussian (`deterministic_eval: false`, as the reference) or returns its mean.
"""
from __future__ import annotations

import torch

from algorithms.common.base import Algorithm
from algorithms.common.networks import GaussianMLP, add_elastic_net_grad_
from algorithms.common.normalizers import Normalizer
from algorithms.common.policy import ActingPolicy, in_blocks
from algorithms.common.validation import mean_action_nll
from bimanual.seeding import Purpose, RolloutStreams

MODES = ("mean", "sample")


def gaussian_modes(deterministic_eval: bool) -> tuple[str, str]:
    """A Gaussian policy's two acting modes, the protocol's first."""
    return MODES if deterministic_eval else MODES[::-1]


def gaussian_action(mean: torch.Tensor, log_std: torch.Tensor, streams: RolloutStreams,
                    mode: str) -> torch.Tensor:
    """The mean, or a sample with each rollout's own noise."""
    if mode == "mean":
        return mean
    if mode != "sample":
        raise ValueError(f"acting mode {mode!r}; valid: {', '.join(MODES)}")
    streams.check(mean.shape[0])
    return mean + streams.step_normal(mean.shape[-1]) * log_std.exp()


class GaussianImitator(Algorithm):
    """Subclasses call `_build_policy` with the observations that fit the normaliser."""

    def _build_policy(self, fit_obs: torch.Tensor) -> None:
        cfg, ctx = self.cfg, self.ctx
        self.norm = Normalizer(ctx.obs_dim, cfg.obsnorm).fit(fit_obs.float()).to(self.device)
        self.net = GaussianMLP(ctx.obs_dim, ctx.act_dim, list(cfg.hidden), cfg.activation).to(self.device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.gen = ctx.torch_generator(Purpose.MINIBATCH)           # minibatches, training samples

    def update(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """One Adam step on NLL + elastic net; returns the NLL (a detached tensor on the
        device: reading it is a host sync, so callers read it when they log)."""
        nll = self.net.nll(self.norm(obs), act)
        self.opt.zero_grad(set_to_none=True)
        nll.backward()
        add_elastic_net_grad_(self.net, self.cfg.l1, self.cfg.l2)
        self.opt.step()
        return nll.detach()

    def sample_action(self, obs: torch.Tensor, streams: RolloutStreams,
                      mode: str | None = None) -> torch.Tensor:
        """The acting policy's action in `mode` (None: the protocol's)."""
        mean = in_blocks(lambda o: self.net.act(self.norm(o), True), self.ctx.policy_block, obs)
        return gaussian_action(mean, self.net.log_std, streams, mode or self.action_modes()[0])

    def heldout(self, data, rows, streams, generator) -> dict:
        obs = data["observation"][rows].float().to(self.device)
        act = data["action"][rows].float().to(self.device)
        z = self.norm(obs)
        return {"loss": float(self.net.nll(z, act)), "pred": self.net.act(z, True), "target": act,
                "baseline_loss": mean_action_nll(act, self.ctx.dataset.data["action"]),
                "log_std_mean": float(self.net.log_std.mean())}

    def action_modes(self) -> tuple[str, ...]:
        return gaussian_modes(self.cfg.deterministic_eval)

    def acting_policy(self, mode: str | None = None) -> ActingPolicy:
        acting = ActingPolicy(lambda obs: self.sample_action(obs, acting.streams, mode),
                              self.device)
        return acting

    def acting_modules(self) -> dict:
        return {"policy": self.net, "norm": self.norm}

    def state_dict(self) -> dict:
        return {"step": self.step, "policy": self.net.state_dict(), "norm": self.norm.state_dict(),
                "opt": self.opt.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.step = state["step"]
        self.net.load_state_dict(state["policy"])
        self.norm.load_state_dict(state["norm"])
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
