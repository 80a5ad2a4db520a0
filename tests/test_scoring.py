"""Scoring: divergence can never pay, evaluation counts what went wrong, the expert scores
100 % through the evaluation loop."""
import numpy as np
import pytest
import torch

from algorithms.common.evaluation import run_evaluation
from algorithms.common.policy import ActingPolicy
from bimanual import make_env
from bimanual.expert import PathInsertionExpert, expert_episode
from bimanual.seeding import Purpose, stream
from bimanual.sim import Simulation
from bimanual.task import QuadInsert

HOLD = np.zeros(18)
HOLD[[0, 3, 9, 12]] = 1.0  # identity rotations, zero velocity


class HoldPolicy(ActingPolicy):
    """Holds still; optionally blows up simulation 0's physics before step `diverge_at`."""

    def __init__(self, env, diverge_at=None, action=HOLD):
        super().__init__(self._hold, "cpu", reset=self._start)
        self.env, self.diverge_at = env, diverge_at
        self.action = torch.as_tensor(action, dtype=torch.float32)

    def _start(self, n, seed):
        self.t = 0

    def _hold(self, obs):
        self.t += 1
        if self.t == self.diverge_at:
            self.env.tasks[0].sim.data.qvel[:] = np.nan
        return self.action.expand(obs.shape[0], -1)


class ExpertPolicy(ActingPolicy):
    """The two-stage expert of every simulation, as a policy (it reads the true state)."""

    def __init__(self, env):
        super().__init__(self._act_all, "cpu", reset=self._start)
        self.experts = [PathInsertionExpert(t) for t in env.tasks]

    def _start(self, n, seed):
        for e in self.experts:
            e.reset()

    def _act_all(self, obs):
        return torch.as_tensor(np.stack([e.act() for e in self.experts]), dtype=torch.float32)


def _evaluate(demos, horizon, policy_factory, n=2):
    env = make_env("zero_noise", demos=demos, num_envs=n, horizon=horizon)
    env.reseed(stream(0, Purpose.EVALUATION, 0))
    return env, run_evaluation(env, policy_factory(env), seed=0, keep_samples=False)


@pytest.mark.slow
def test_divergence_is_charged_the_worst_reward_up_to_the_horizon(demos):
    horizon, k = 50, 3
    _, short = _evaluate(demos, k - 1, lambda e: HoldPolicy(e))  # the same first k-1 steps
    env, blown = _evaluate(demos, horizon, lambda e: HoldPolicy(e, diverge_at=k))
    _, held = _evaluate(demos, horizon, lambda e: HoldPolicy(e))
    worst = env.tasks[0].worst_step_reward
    assert worst == -2.0  # the minimum of the paper's per-step reward
    expected = short["returns"][0] + worst * (horizon - k + 1)
    assert blown["returns"][0] == pytest.approx(expected, abs=1e-4)
    assert blown["unstable_episodes"] == 1 and held["unstable_episodes"] == 0
    assert blown["lengths"][0] == k
    # surviving (with any rewards, each >= -2) is never worse than diverging
    assert blown["returns"][0] <= held["returns"][0]
    assert blown["returns"][0] <= short["returns"][0] + worst * (horizon - k + 1) + 1e-6
    assert blown["returns"][1] == pytest.approx(held["returns"][1])  # the other rollout is untouched


def test_evaluation_counts_invalid_rotations(demos):
    _, ev = _evaluate(demos, 5, lambda e: HoldPolicy(e, action=np.zeros(18)))
    assert ev["invalid_rotations"] == 2 * 2 * 5  # 2 arms x 2 rollouts x 5 steps
    assert ev["singular_steps"] == 0 and ev["unstable_episodes"] == 0  # held arms are far from singular


@pytest.mark.slow
def test_expert_through_run_evaluation_succeeds_with_its_own_return(demos, cfg):
    one = [demos[0]]
    env, ev = _evaluate(one, cfg.task.eval_horizon, ExpertPolicy)
    assert ev["success_rate"] == 1.0 and ev["unstable_episodes"] == 0
    task = QuadInsert(Simulation(cfg.scene), cfg, np.random.default_rng(0))
    ref = expert_episode(task, PathInsertionExpert(task), demos[0], cfg.task.eval_horizon)
    assert ref["success"]
    assert ev["returns"] == pytest.approx([ref["return"]] * 2, abs=1e-3)
    assert ev["lengths"] == [ref["length"]] * 2
