"""Action Chunking with Transformers (paper §III-E; settings of the authors' reference code).

A conditional VAE over action chunks. Encoder (training only): a transformer over
[CLS, observation window, action chunk] tokens with sinusoidal positions; the CLS output
gives the posterior q(z | o, a) of a small latent. Decoder: a transformer encoder over the
memory [latent, observation] (learned positions) and a transformer decoder whose learned
queries, one per predicted step, read that memory. Loss: L1 on the normalised chunk plus
kl_weight x KL(q || N(0, I)). At inference z = 0 (the prior mean); rows H-1 .. H+A-2 of the
chunk are executed, optionally with temporal ensembling.
"""
from __future__ import annotations

import math

import torch
from torch import nn

from algorithms.common.base import register
from algorithms.common.chunked_policy import ChunkedImitator
from algorithms.config.act import ACTConfig


def sinusoid(n: int, dim: int) -> torch.Tensor:
    pos = torch.arange(n).unsqueeze(1)
    div = torch.exp(torch.arange(0, dim, 2) * (-math.log(10000.0) / dim))
    pe = torch.zeros(n, dim)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div)
    return pe


class ACTModel(nn.Module):
    def __init__(self, obs_dim, act_dim, obs_horizon, pred_horizon, hidden, heads, ff, enc_layers,
                 dec_layers, latent, dropout, activation):
        super().__init__()
        if hidden % heads:
            raise ValueError(f"algo.hidden={hidden} must be divisible by algo.heads={heads}")
        self.latent = latent
        layer = lambda: nn.TransformerEncoderLayer(hidden, heads, ff, dropout, activation,  # noqa: E731
                                                   batch_first=True, norm_first=False)
        # CVAE encoder
        self.cls = nn.Parameter(torch.zeros(1, 1, hidden))
        self.enc_obs = nn.Linear(obs_dim * obs_horizon, hidden)
        self.enc_act = nn.Linear(act_dim, hidden)
        self.register_buffer("enc_pos", sinusoid(2 + pred_horizon, hidden).unsqueeze(0))
        self.encoder = nn.TransformerEncoder(layer(), enc_layers, enable_nested_tensor=False)
        self.to_latent = nn.Linear(hidden, 2 * latent)
        # decoder
        self.mem_latent = nn.Linear(latent, hidden)
        self.mem_obs = nn.Linear(obs_dim * obs_horizon, hidden)
        self.mem_pos = nn.Parameter(torch.zeros(1, 2, hidden))
        self.mem_encoder = nn.TransformerEncoder(layer(), enc_layers, enable_nested_tensor=False)
        self.queries = nn.Parameter(torch.zeros(1, pred_horizon, hidden))
        self.decoder = nn.TransformerDecoder(
            nn.TransformerDecoderLayer(hidden, heads, ff, dropout, activation, batch_first=True,
                                       norm_first=False), dec_layers)
        self.head = nn.Linear(hidden, act_dim)
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)
        nn.init.normal_(self.queries, std=0.02)
        nn.init.normal_(self.mem_pos, std=0.02)

    def encode(self, obs_flat, chunk):
        b = obs_flat.shape[0]
        tokens = torch.cat([self.cls.expand(b, -1, -1), self.enc_obs(obs_flat).unsqueeze(1),
                            self.enc_act(chunk)], dim=1) + self.enc_pos
        mu, logvar = self.to_latent(self.encoder(tokens)[:, 0]).chunk(2, dim=-1)
        return mu, logvar

    def decode(self, obs_flat, z):
        memory = torch.stack([self.mem_latent(z), self.mem_obs(obs_flat)], dim=1) + self.mem_pos
        memory = self.mem_encoder(memory)
        out = self.decoder(self.queries.expand(obs_flat.shape[0], -1, -1), memory)
        return self.head(out)


@register
class ACT(ChunkedImitator):
    name = "act"
    Config = ACTConfig

    def __init__(self, cfg: ACTConfig, ctx):
        self.temporal_ensemble, self.ensemble_k = cfg.temporal_ensemble, cfg.ensemble_k
        super().__init__(cfg, ctx)
        self.model = ACTModel(ctx.obs_dim, ctx.act_dim, cfg.obs_horizon, cfg.pred_horizon,
                              cfg.hidden, cfg.heads, cfg.ff, cfg.enc_layers, cfg.dec_layers,
                              cfg.latent, cfg.dropout, cfg.activation).to(self.device)
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.lr,
                                     weight_decay=cfg.weight_decay)

    def terms(self, obs_w, chunk, eps):
        """L1 of the chunk decoded from z = mu + sigma * eps, KL of the posterior to N(0, I),
        and the loss L1 + kl_weight * KL."""
        obs_flat = obs_w.flatten(1)
        mu, logvar = self.model.encode(obs_flat, chunk)
        pred = self.model.decode(obs_flat, mu + eps * (0.5 * logvar).exp())
        l1 = (pred - chunk).abs().mean()
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
        return {"loss": l1 + self.cfg.kl_weight * kl, "l1": l1, "kl": kl}

    def loss(self, obs_w, chunk):
        eps = self.randn((chunk.shape[0], self.model.latent), self.gen)
        return self.terms(obs_w, chunk, eps)

    def heldout_terms(self, obs_w, chunk, generator):
        """The posterior mean (eps = 0); baseline: the L1 of the mean action's chunk (0 in
        min-max units is not the mean, so it is taken explicitly)."""
        out = {k: float(v) for k, v in self.terms(obs_w, chunk, torch.zeros(
            chunk.shape[0], self.model.latent, device=chunk.device)).items()}
        mean = self.act_norm(self.ctx.dataset.data["action"].float().mean(0).to(chunk.device))
        out["baseline_loss"] = float((chunk - mean).abs().mean())
        return out

    def predict(self, obs_w, noise=None):  # z = 0 at inference: nothing is drawn
        obs_flat = obs_w.flatten(1)
        z = torch.zeros(obs_flat.shape[0], self.model.latent, device=obs_flat.device)
        return self.model.decode(obs_flat, z)
