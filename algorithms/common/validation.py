"""Held-out validation: does the policy predict the expert on states it never trained on?

At every evaluation, on evenly spaced transitions of the validation split's expert data
(episodes from their own original demos and seeds), each algorithm reports (`Algorithm.heldout`)
its own training loss there, the action its acting policy would execute there (BC, DAgger,
GAIL: the mean; ACT, Diffusion: the executed rows of the predicted chunk at the run's
inference settings; IBC: the Langevin argmin at its inference settings) with the expert's
actions for them, and its learning diagnostics. Here those actions become errors, split by
what an action holds per arm:

- `val/pos_err`: mean |v - v*| (m/s) of the commanded velocity, over rows, executed steps and
  both arms;
- `val/rot_err`: mean geodesic angle (rad) between the delta rotations the two 6-D encodings
  decode to (Gram-Schmidt, as the env decodes them).

The same numbers for the mean-action predictor (the training data's mean action everywhere)
are the baseline `val/baseline_*`, with the algorithm's loss for it (`val/baseline_loss`),
so a curve can be read against "learned nothing". Stochastic acting draws from the run's
VALIDATION stream (k, row), never from an evaluation's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bimanual.rotations import decode_6d
from bimanual.task import ACTION_ROTATION, ACTION_VELOCITY

ROT = ACTION_ROTATION.tolist()   # per arm: 6-D delta rotation, then velocity (3)
POS = ACTION_VELOCITY.tolist()


@dataclass
class HeldOut:
    """The held-out transitions: the validation split's data and the rows evaluated on."""
    data: object          # TensorDict: observation, action, episode
    rows: torch.Tensor    # indices into data
    mean_action: torch.Tensor  # the training data's mean action (the baseline's prediction)

    @classmethod
    def from_data(cls, val_data, train_actions: torch.Tensor, max_rows: int) -> "HeldOut":
        n = len(val_data["action"])
        rows = torch.linspace(0, n - 1, min(n, max_rows)).round().long().unique()
        return cls(val_data, rows, train_actions.float().mean(0))


def action_errors(pred: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
    """Position (m/s) and rotation (rad) errors of actions (..., 18) against the expert's."""
    p = pred.detach().double().cpu().reshape(-1, pred.shape[-1]).numpy()
    t = target.detach().double().cpu().reshape(-1, target.shape[-1]).numpy()
    pos = np.linalg.norm((p[:, POS] - t[:, POS]).reshape(-1, 2, 3), axis=-1)
    r_p, _ = decode_6d(p[:, ROT].reshape(-1, 2, 6))
    r_t, _ = decode_6d(t[:, ROT].reshape(-1, 2, 6))
    cos = (np.einsum("...ij,...ij->...", r_p, r_t) - 1.0) / 2.0  # trace(R_p^T R_t) = 1 + 2 cos
    return {"pos_err": float(pos.mean()), "rot_err": float(np.arccos(np.clip(cos, -1, 1)).mean())}


def mean_action_nll(target: torch.Tensor, train_actions: torch.Tensor) -> float:
    """The Gaussian NLL (summed over action dims, mean over rows) of `target` under the
    training actions' mean and std: a Gaussian imitator's loss for the mean-action baseline."""
    a = train_actions.float().to(target.device)
    dist = torch.distributions.Normal(a.mean(0), a.std(0).clamp_min(1e-6))
    return float(-dist.log_prob(target).sum(-1).mean())


def validate(algo, held: HeldOut, k: int) -> dict[str, float]:
    """Evaluation k's held-out record, keys prefixed `val/` (see the module docstring)."""
    from bimanual import seeding
    from bimanual.seeding import Purpose, RolloutStreams

    seed = algo.ctx.seed
    streams = RolloutStreams(seeding.rollout_seeds(seed, Purpose.VALIDATION, (k, 0),
                                                   len(held.rows)), algo.device)
    gen = seeding.torch_generator(seed, Purpose.VALIDATION, k, 1)  # loss-side samples
    with torch.no_grad():
        out = algo.heldout(held.data, held.rows, streams, gen)
    pred, target = out.pop("pred"), out.pop("target")
    rec = {f"val/{key}": v for key, v in action_errors(pred, target).items()}
    base = held.mean_action.to(target.device).expand_as(target)
    rec.update({f"val/baseline_{key}": v for key, v in action_errors(base, target).items()})
    rec.update({f"val/{key}": float(v) for key, v in out.items()})
    return rec
