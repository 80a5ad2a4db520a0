"""Behavioural cloning (paper §III-A, with the settings of the authors' reference implementation).

The Gaussian MLP imitator (`algorithms.common.gaussian`: 3 x 512 tanh, state-independent
log-std) maximises the likelihood of the expert's actions: loss = NLL + elastic net on the
weights. Minibatches of 128 are drawn i.i.d. with replacement from the expert transitions
(a TorchRL replay buffer); `iterations` gradient steps in all.
"""
from __future__ import annotations

from algorithms.common.base import register
from algorithms.common.data import sample_minibatches, transition_buffer
from algorithms.common.gaussian import GaussianImitator
from algorithms.common.networks import elastic_net
from algorithms.config.bc import BCConfig


@register
class BC(GaussianImitator):
    name = "bc"
    Config = BCConfig
    unit = "steps"
    draws_per_call = 10  # minibatches drawn per replay-buffer call (same i.i.d. distribution)

    def __init__(self, cfg: BCConfig, ctx):
        super().__init__(cfg, ctx)
        data = ctx.dataset.data
        self._build_policy(data["observation"])
        self.buffer = transition_buffer(data, ["observation", "action"], self.gen, replacement=True)
        self.total_steps = int(cfg.iterations)

    def train_until(self, step: int) -> None:
        cfg = self.cfg
        while self.step < step:
            k = min(self.draws_per_call, step - self.step)
            for batch in sample_minibatches(self.buffer, k, cfg.batch_size, self.device):
                nll = self.update(batch["observation"], batch["action"])
                self.step += 1
                self.ctx.progress(self.step)
                if self.step % cfg.log_every == 0:
                    nll, penalty = float(nll), float(elastic_net(self.net, cfg.l1, cfg.l2))
                    self.ctx.log({"train/nll": nll, "train/loss": nll + penalty,
                                  "train/log_std": float(self.net.log_std.detach().mean())}, self.step)
