"""TorchRL adapter: a lean `EnvBase` over one or several simulations of the task.

TorchRL's `DMControlWrapper` rejects composer environments and would add ~0.8 ms a step, so
this adapter drives `QuadInsert` directly. With `num_envs=n` one env steps n simulations
(batch_size [n]): evaluation and collection then pay TorchRL's per-call overhead once per
batch, not once per simulation.

Keys: `observation` (36, float32), `action` (18), `reward`, `done`/`terminated`/`truncated`,
`success` (the insertion test), `unstable` (the physics diverged: the episode ends and the next
reset restores a clean state); with `step_count=True` also `step_count` (int64, steps since each
row's reset), counted as TorchRL's `StepCounter` transform counts them, without the transform's
per-step pass over the TensorDict (GAIL's value net reads it). The flags are the task's own `QuadInsert.status(horizon)`
(terminated = success or unstable, truncated = horizon reached first); done = either.

Divergence is never a way out: the step on which a simulation becomes unstable is charged the
worst per-step reward (`QuadInsert.worst_step_reward`, -2 with the paper's reward) for itself
and every step left up to the horizon, so an episode that blows up scores exactly as badly as
surviving to the horizon with the worst possible reward at every step.

Seeding: `reseed(seed_sequence)` (or TorchRL's `set_seed(int)`) gives simulation i of the
batch two streams of its own, for its start-demo draws and for its noise, both children of
the sequence's child i; a share of a batch split over processes counts i from its first row.
So simulation i sees the same episodes whatever the batch size or the split. Callers take the
sequence from `bimanual.seeding` so that evaluation and training collection never share one.
"""
from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from bimanual.config import EnvConfig
from bimanual.course import OriginalDemo
from bimanual.sim import Simulation
from bimanual.task import ACT_DIM, OBS_DIM, QuadInsertBatch


def validate_action(action: np.ndarray, batch: int) -> np.ndarray:
    """(batch, 18) float64 or a ValueError that names the problem; nothing reaches physics."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (batch, ACT_DIM) and not (batch == 1 and a.shape == (ACT_DIM,)):
        raise ValueError(f"action must have shape ({batch}, {ACT_DIM}) (per arm: 6-D rotation, "
                         f"then velocity; left arm first); got {tuple(a.shape)}")
    a = a.reshape(batch, ACT_DIM)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[:4].tolist()
        raise ValueError(f"action contains NaN or inf at (env, index) {bad}; nothing was applied")
    return a


def row_streams(seed: np.random.SeedSequence, row: int) -> list[np.random.SeedSequence]:
    """Batch row `row`'s (start draws, noise) streams under `seed`: child `row` of `seed`, as
    `seed.spawn` would make it, without changing `seed`."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, row)).spawn(2)


def first_starts(seed: np.random.SeedSequence, rows: int, n_demos: int) -> list[int]:
    """The demo each of `rows` rows starts its first episode from after `reseed(seed)`, out
    of `n_demos`: what an evaluation's rollouts start from, known before any env is built."""
    return [int(np.random.default_rng(row_streams(seed, i)[0]).integers(n_demos))
            for i in range(rows)]


class BimanualEnv(EnvBase):
    def __init__(self, cfg: EnvConfig, demos: list[OriginalDemo], num_envs: int | None = None,
                 horizon: int | None = None, seed: int | None = None, device: str = "cpu",
                 expert_labels: bool = False, step_count: bool = False):
        if not any(d is not None for d in demos):
            raise ValueError("BimanualEnv needs at least one original demo to start episodes from")
        batch = torch.Size([num_envs]) if num_envs else torch.Size([])
        super().__init__(device=device, batch_size=batch)
        self.cfg = cfg
        self.demos = list(demos)
        self.n = num_envs or 1
        self.horizon = int(horizon or cfg.task.eval_horizon)
        base = Simulation(cfg.scene)
        # a None entry: a demo this env was not given (`run_data.evaluation_starts` gives only
        # those an evaluation's rollouts start from); drawing it is an error
        sizes = {len(d.grasp_state) for d in self.demos if d is not None and d.grasp_state is not None}
        if sizes - {base.state_size}:
            raise ValueError(f"these original demos' start states hold {sorted(sizes)} values, "
                             f"this scene ({cfg.scene.variant}) has {base.state_size}: they were "
                             f"made in another scene variant; make them in this one (make_env "
                             f"without demos=, or bimanual.demos with scene={cfg.scene.variant})")
        sims = [base] + [Simulation(cfg.scene, base.scene) for _ in range(self.n - 1)]
        self.batch = QuadInsertBatch(sims, cfg, [np.random.default_rng() for _ in sims])
        self.tasks = [self.batch.view(i) for i in range(self.n)]  # per-simulation views
        # expert_labels: every output carries `expert_action`, the two-stage expert's action
        # (with the env's action noise) for the state just reached: DAgger's labels
        self.expert_labels = expert_labels
        if expert_labels:
            from bimanual.expert import PathInsertionExpert
            self.experts = [PathInsertionExpert(t) for t in self.tasks]
            self._labels = np.zeros((self.n, ACT_DIM))
        self.step_count = step_count
        self._count = np.zeros(self.n, dtype=np.int64)
        self._obs = np.zeros((self.n, OBS_DIM))
        self._rew = np.zeros((self.n, 1))
        # one task.Status per row: terminated, truncated, success, unstable
        self._flags = np.zeros((self.n, 4), dtype=bool)
        self._make_specs()
        self._set_seed(seed)

    def _make_specs(self):
        b = self.batch_size
        self.observation_spec = Composite(
            observation=Unbounded((*b, OBS_DIM), dtype=torch.float32),
            success=Binary(n=1, shape=(*b, 1), dtype=torch.bool),
            unstable=Binary(n=1, shape=(*b, 1), dtype=torch.bool),
            shape=b,
        )
        if self.expert_labels:
            self.observation_spec["expert_action"] = Unbounded((*b, ACT_DIM), dtype=torch.float32)
        if self.step_count:  # StepCounter's spec: from 0 up, no limit
            self.observation_spec["step_count"] = Bounded(
                0, torch.iinfo(torch.int64).max, (*b, 1), dtype=torch.int64)
        self.action_spec = Bounded(-100.0, 100.0, (*b, ACT_DIM), dtype=torch.float32)
        self.reward_spec = Unbounded((*b, 1), dtype=torch.float32)
        flag = lambda: Binary(n=1, shape=(*b, 1), dtype=torch.bool)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=b)

    # --------------------------------------------------------------------------- seeding
    def reseed(self, seed: np.random.SeedSequence) -> None:
        """Seed every simulation's start draws and noise from one seed sequence."""
        self._set_seed(seed)

    first_row = 0  # the batch row of simulation 0 (a share of a split batch: `bimanual.parallel`)

    def _set_seed(self, seed: int | np.random.SeedSequence | None):
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._start_rngs = []
        for i, noise in enumerate(self.batch.noises):
            start, noise_stream = row_streams(ss, self.first_row + i)
            self._start_rngs.append(np.random.default_rng(start))
            noise.rng = np.random.default_rng(noise_stream)
        return seed

    # ----------------------------------------------------------------------------- core
    def _pack(self, reward: bool) -> TensorDict:
        b = self.batch_size
        flags = np.empty((self.n, 5), dtype=bool)  # a copy: the buffers are reused next step
        flags[:, :4] = self._flags
        flags[:, 4] = self._flags[:, 0] | self._flags[:, 1]
        f = torch.from_numpy(flags).reshape(*b, 5).split(1, dim=-1)
        out = {
            "observation": torch.from_numpy(self._obs.astype(np.float32)).reshape(*b, OBS_DIM),
            "terminated": f[0], "truncated": f[1], "success": f[2], "unstable": f[3],
            "done": f[4],
        }
        if reward:
            out["reward"] = torch.from_numpy(self._rew.astype(np.float32)).reshape(*b, 1)
        if self.expert_labels:
            out["expert_action"] = torch.from_numpy(
                self._labels.astype(np.float32)).reshape(*b, ACT_DIM)
        if self.step_count:
            out["step_count"] = torch.from_numpy(self._count.copy()).reshape(*b, 1)
        if self.device.type != "cpu":  # TensorDict moves the entries there
            return TensorDict(out, batch_size=b, device=self.device)
        # every entry is built here on the CPU with the specs' shapes and dtypes: skip checks
        return TensorDict._new_unsafe(out, batch_size=b, device=self.device)

    def _step_proc_data(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        """`_pack` already gives every reward and done key with its spec's shape and dtype, so
        TorchRL's generic completion (spec lookups, missing-key filling) is skipped: it cost
        as much per call as the task's own batched algebra. With `run_type_checks` on, the
        generic path runs and checks them."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = np.ones(self.n, dtype=bool)
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict["_reset"].reshape(self.n).cpu().numpy()
        for i in np.flatnonzero(mask):
            index = int(self._start_rngs[i].integers(len(self.demos)))
            demo = self.demos[index]
            if demo is None:
                raise ValueError(f"row {self.first_row + i} starts from original demo {index}, "
                                 f"which this env was not given: give the run's whole set of "
                                 f"original demos (its data) to roll out beyond the evaluation's")
            self._obs[i] = self.tasks[i].reset(demo)
            self._flags[i] = False
            self._count[i] = 0
            if self.expert_labels:
                self.experts[i].reset()
                self._labels[i] = self.experts[i].act()
        return self._pack(reward=False)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = validate_action(tensordict["action"].detach().cpu().numpy(), self.n)
        self._count += 1  # every row, finished ones too, as StepCounter counts
        finished = self._flags[:, 0] | self._flags[:, 1]
        self._rew[finished] = 0.0  # finished and not reset yet: hold still, stay done
        rows = np.flatnonzero(~finished)
        if len(rows):
            batch = self.batch
            batch.step(actions[rows] if len(rows) < self.n else actions, rows)
            self._flags[rows] = flags = batch.status(self.horizon, rows)
            unstable = flags[:, 3]
            if unstable.any():  # keep the last finite observation; charge the rest of the episode
                bad = rows[unstable]
                self._rew[bad, 0] = batch.worst_step_reward * (self.horizon - batch.t[bad] + 1)
                rows = rows[~unstable]
            if len(rows):
                self._obs[rows] = batch.observe(rows)
                self._rew[rows, 0] = batch.reward(rows)
                if self.expert_labels:
                    for i in rows:
                        self._labels[i] = self.experts[i].act()
        return self._pack(reward=True)

    # ------------------------------------------------------------------------ extras
    def counters(self) -> dict[str, int]:
        """Running totals over all simulations: 6-D rotations that were invalid (mapped to the
        identity) and control steps whose OSC needed the singular-case pseudo-inverse."""
        return {"invalid_rotations": int(self.batch.invalid_rotations.sum()),
                "singular_steps": self.batch.osc.singular_steps}

    def cameras(self) -> list[str]:
        """The scene's camera names (what `render` takes)."""
        model = self.tasks[0].sim.physics.model
        return [model.id2name(i, "camera") for i in range(model.ncam)] if model.ncam else []

    def render(self, index: int = 0, camera: str = "front", width: int | None = None,
               height: int | None = None) -> np.ndarray:
        """Offscreen RGB frame (H, W, 3) of simulation `index` (set MUJOCO_GL=egl headless)."""
        sc = self.cfg.scene
        physics = self.tasks[index].sim.physics
        return physics.render(height or sc.render_height, width or sc.render_width,
                              camera_id=f"{camera}")
