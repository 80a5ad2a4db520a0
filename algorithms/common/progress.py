"""One progress bar for a whole run: training and evaluations, with the run's ETA.

The bar counts the algorithm's own training unit (iterations, rounds, epochs; fractions
allowed). Its ETA covers everything left: the remaining training at the measured rate (seconds
per unit so far, resumed runs included) plus the remaining evaluations at the mean measured
cost of one (while the first one runs, extrapolated from its share of env steps done).
"""
from __future__ import annotations

import time

from tqdm import tqdm


def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    s = int(max(seconds, 0))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class RunProgress:
    def __init__(self, total: int, num_evals: int, unit: str, *, step: float = 0.0,
                 train_wall_s: float = 0.0, eval_walls: list[float] | None = None,
                 eval_max_steps: int = 1, desc: str = "run", enabled: bool = True,
                 min_interval_s: float = 1.0):
        self.total, self.num_evals = total, num_evals
        self.eval_walls = list(eval_walls or [])
        self.eval_max_steps = max(1, eval_max_steps)
        self.step = float(step)
        self.train_wall_before = train_wall_s
        self.min_interval = min_interval_s
        self._segment: tuple[float, float] | None = None  # (wall at start, step at start)
        self._eval: tuple[float, int] | None = None       # (wall at start, steps done)
        self._last = 0.0
        self.bar = tqdm(total=total, initial=step, unit=unit, desc=desc, disable=not enabled,
                        dynamic_ncols=True,
                        bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.1f}/{total} {unit} "
                                   "[{elapsed}{postfix}]")
        self._show("")

    # --------------------------------------------------------------------- estimates
    def _train_rate(self) -> float | None:
        wall = self.train_wall_before
        if self._segment is not None:
            wall += time.perf_counter() - self._segment[0]
        return wall / self.step if self.step > 0 and wall > 0 else None

    def _eval_cost(self) -> float | None:
        if self.eval_walls:
            return sum(self.eval_walls) / len(self.eval_walls)
        if self._eval is not None and self._eval[1] > 0:
            t0, done = self._eval
            return (time.perf_counter() - t0) * self.eval_max_steps / done
        return None

    def eta(self) -> float | None:
        rate, cost = self._train_rate(), self._eval_cost()
        evals_left = self.num_evals - len(self.eval_walls)
        if rate is None or (evals_left and cost is None):
            return None
        left = (self.total - self.step) * rate + evals_left * (cost or 0.0)
        if self._eval is not None and self._eval[1] > 0 and cost is not None:
            left -= min(cost, time.perf_counter() - self._eval[0])  # the running one is partly done
        return left

    def _show(self, what: str, force: bool = True) -> None:
        now = time.perf_counter()
        if not force and now - self._last < self.min_interval:
            return
        self._last = now
        self.bar.n = round(self.step, 1)
        self.bar.set_postfix_str(f"run ETA {_clock(self.eta())}{' | ' + what if what else ''}",
                                 refresh=False)
        self.bar.refresh()

    # ----------------------------------------------------------------------- events
    def start_training(self) -> None:
        self._segment = (time.perf_counter(), self.step)

    def train(self, step: float) -> None:
        """The algorithm reached `step` (its own unit; may be fractional)."""
        self.step = float(step)
        self._show("training", force=False)

    def end_training(self, train_wall_s: float) -> None:
        self._segment = None
        self.train_wall_before = train_wall_s

    def start_eval(self, k: int) -> None:
        self._eval = (time.perf_counter(), 0)
        self._k = k
        self._show(f"eval {k + 1}/{self.num_evals}")

    def eval_step(self, steps: int) -> None:
        self._eval = (self._eval[0], steps)
        self._show(f"eval {self._k + 1}/{self.num_evals}: {steps} env steps", force=False)

    def end_eval(self, wall_s: float) -> None:
        self._eval = None
        self.eval_walls.append(wall_s)
        self._show("")

    def close(self) -> None:
        self.bar.close()
