"""Algorithm pieces: the elastic net shrinks weights; DAgger aggregates expert labels."""
import numpy as np
import pytest
import torch

from helpers import context, make

from algorithms.common.evaluation import evaluation_steps
from algorithms.common.networks import GaussianMLP, add_elastic_net_grad_, elastic_net
from algorithms.common.normalizers import Normalizer
from bimanual import make_env
from bimanual.expert import PathInsertionExpert
from bimanual.sim import Simulation
from bimanual.task import QuadInsert


def test_elastic_net_really_shrinks_weights():
    torch.manual_seed(0)
    p = GaussianMLP(36, 18, [64, 64])
    for w in p.parameters():
        if w.ndim >= 2:
            torch.nn.init.normal_(w)
    before = float(elastic_net(p, 0.1, 0.1))
    opt = torch.optim.SGD(p.parameters(), lr=0.1)
    for _ in range(20):
        opt.zero_grad()
        for w in p.parameters():
            w.grad = torch.zeros_like(w)  # no data gradient: only the penalty acts
        add_elastic_net_grad_(p, 0.1, 0.1)
        opt.step()
    after = float(elastic_net(p, 0.1, 0.1))
    assert after < 0.8 * before
    assert torch.equal(p.log_std, torch.zeros(18))  # log-std exempt


def test_evaluation_schedule_is_evenly_spaced():
    assert evaluation_steps(100_000, 10) == list(range(10_000, 100_001, 10_000))
    assert evaluation_steps(40, 10) == [4, 8, 12, 16, 20, 24, 28, 32, 36, 40]


def test_normalizer_standardises_expert_data():
    x = torch.randn(1000, 36) * 3 + 5
    n = Normalizer(36, "expertdata").fit(x)
    y = n(x)
    assert torch.allclose(y.mean(0), torch.zeros(36), atol=1e-5)
    assert torch.allclose(y.std(0), torch.ones(36), atol=1e-2)
    assert torch.allclose(Normalizer(36, "none").fit(x)(x), x)


class _Data:
    def __init__(self, obs):
        self.data = {"observation": obs, "action": torch.zeros(len(obs), 18)}


DAGGER = dict(rounds=2, rollouts_per_round=2, epochs=1, max_updates_per_round=None, batch_size=32,
              lr=5e-5, hidden=[32, 32], activation="tanh", obsnorm="none", beta0=1.0,
              beta_decay=0.95, l1=0.0, l2=0.0, deterministic_eval=False)


def _dagger(demos, cfg, horizon=40, **over):
    import functools

    def env_factory(n, expert_labels=False):
        return functools.partial(make_env, cfg, num_envs=n, horizon=horizon, demos=demos,
                                 expert_labels=expert_labels)

    ctx = context(_Data(torch.randn(100, 36)), env_factory=env_factory, train_horizon=horizon)
    return make("dagger", dict(DAGGER, **over), ctx)


@pytest.mark.slow
def test_dagger_aggregate_grows_with_expert_labels(demos, cfg):
    algo = _dagger(demos, cfg)
    assert len(algo.collect(0)) == 80  # 2 rollouts x 40 steps
    algo.train_until(1)
    n1 = len(algo.buffer)
    algo.train_until(2)
    assert n1 == 80 and len(algo.buffer) == 160
    assert algo.beta(0) == 1.0 and abs(algo.beta(1) - 0.95) < 1e-12
    # labels are the expert's actions: at a reset state they equal a fresh expert's action
    env = make_env(cfg, demos=[demos[0]], expert_labels=True, horizon=40)
    td = env.reset()
    task = QuadInsert(Simulation(cfg.scene), cfg, np.random.default_rng(0))
    expert = PathInsertionExpert(task)
    task.reset(demos[0])
    expert.reset()
    assert np.allclose(td["expert_action"].numpy(), expert.act(), atol=1e-6)


def test_beta_one_executes_the_expert_labels(demos, cfg):
    from torchrl.collectors import Collector

    from algorithms.dagger import BetaMixture

    algo = _dagger(demos, cfg, horizon=30, hidden=[16])
    env = algo.ctx.make_env(1, expert_labels=True)
    batch = next(iter(Collector(env, BetaMixture(algo.acting_policy(), 1.0), frames_per_batch=30,
                                total_frames=30, auto_register_policy_transforms=False)))
    assert torch.allclose(batch["action"], batch["expert_action"], atol=1e-6)


def test_dagger_with_beta_below_one_stores_the_expert_label(demos, cfg):
    algo = _dagger(demos, cfg, horizon=30, hidden=[16], rounds=1, beta0=0.5)
    seen = []
    collect = algo.collect
    algo.collect = lambda r: seen.append(collect(r)) or seen[-1]
    algo.train_until(1)
    batch = seen[0]
    stored = algo.buffer[:len(algo.buffer)]
    assert torch.equal(stored["observation"], batch["observation"])
    assert torch.equal(stored["expert_action"], batch["expert_action"])
    # the executed actions were the mixture, measurably different from the labels
    assert (batch["action"] - batch["expert_action"]).abs().mean() > 0.05


@pytest.mark.slow
def test_dagger_resumes_with_its_aggregate(demos, cfg):
    import io

    a = _dagger(demos, cfg, horizon=20, rounds=2)
    a.train_until(1)
    saved = io.BytesIO()
    torch.save(a.state_dict(), saved)
    saved.seek(0)
    b = _dagger(demos, cfg, horizon=20, rounds=2)
    b.load_state_dict(torch.load(saved, weights_only=True))
    assert len(b.buffer) == len(a.buffer) == 40
    for algo in (a, b):
        torch.manual_seed(0)
        algo.train_until(2)
    assert all(torch.equal(p, q) for p, q in zip(a.net.parameters(), b.net.parameters()))


@pytest.mark.slow
def test_dagger_collects_with_worker_processes(demos, cfg):
    """workers=2: one MultiSyncCollector for the run; every round its worker copies act with
    the refitted weights and that round's beta, reseeded per round (same seed, same batch)."""
    over = dict(horizon=15, hidden=[16], rounds=2, rollouts_per_round=2, workers=2,
                beta0=0.5, beta_decay=1e-9, deterministic_eval=True)
    a, b = _dagger(demos, cfg, **over), _dagger(demos, cfg, **over)
    try:
        first = a.collect(0)  # beta 0.5
        assert len(first) == 30 and torch.equal(first["observation"], b.collect(0)["observation"])
        mixed = 0.5 * first["expert_action"] + 0.5 * a.net.act(a.norm(first["observation"]), True)
        assert torch.allclose(first["action"], mixed, atol=1e-5)
        stale = [p.detach().clone() for p in a.net.parameters()]
        with torch.no_grad():  # a refit, made large enough to see
            for p in a.net.parameters():
                p.add_(0.1 * torch.randn_like(p))
        collector = a._collector
        second = a.collect(1)  # beta ~0: the workers' novice alone, with the new weights
        assert a._collector is collector  # the same workers, not new ones
        novice = a.net.act(a.norm(second["observation"]), True)
        assert torch.allclose(second["action"], novice, atol=1e-5)
        with torch.no_grad():
            for p, old in zip(a.net.parameters(), stale):
                p.copy_(old)
        assert not torch.allclose(second["action"], a.net.act(a.norm(second["observation"]), True),
                                  atol=1e-3)  # the old weights would have acted otherwise
    finally:
        a.close()
        b.close()


def test_unknown_algorithm_key_lists_the_valid_ones():
    import pytest

    from algorithms.config import AlgoConfigError, typed_config

    import dataclasses

    from algorithms.config import algo_config

    def values(name: str, **changed) -> dict:
        return {**dataclasses.asdict(algo_config(name)), **changed}

    with pytest.raises(AlgoConfigError, match="algo.lrr is not a setting of bc .*; valid keys: .*lr"):
        typed_config(values("bc", lrr=1.0))
    with pytest.raises(AlgoConfigError, match="unknown algorithm 'nope'"):
        typed_config({"name": "nope"})
    with pytest.raises(AlgoConfigError, match="algo.beta_decay=1.5 must lie in"):
        typed_config(values("dagger", beta_decay=1.5))
    with pytest.raises(AlgoConfigError, match="bad value"):
        typed_config(values("bc", lr="fast"))


def test_each_setting_has_one_home():
    """The dataclass is the schema (a type and a description per field, no value); the
    hyperparameters' values live only in conf/train/algo/<name>.yaml, the training lengths only
    in the budget files, and a reduced budget never restates a value it does not change."""
    import dataclasses
    from pathlib import Path

    from omegaconf import MISSING, OmegaConf

    from algorithms.common.base import algorithm_class, registered
    from algorithms.config import config_class, registered_names

    conf = Path(__file__).resolve().parents[1] / "conf" / "train"
    assert sorted(p.stem for p in (conf / "algo").glob("*.yaml")) == registered_names() == registered()
    for name in registered_names():
        assert algorithm_class(name).Config is config_class(name), name
        fields = dataclasses.fields(config_class(name))
        for f in fields:
            assert f.default == MISSING and f.default_factory is dataclasses.MISSING, (name, f.name)
            assert len(f.metadata.get("description", "")) > 10, (name, f.name)
        lengths = {f.name for f in fields if f.metadata["length"]}
        assert lengths, name
        values = OmegaConf.to_container(OmegaConf.load(conf / "algo" / f"{name}.yaml"))
        assert set(values) == {f.name for f in fields} - lengths, name
        for budget in ("paper", "cpu", "smoke"):
            given = OmegaConf.to_container(OmegaConf.load(conf / "budget" / budget / f"{name}.yaml"))
            assert lengths <= set(given), (name, budget)
            assert set(given) <= {f.name for f in fields}, (name, budget)
            if budget == "paper":
                assert set(given) == lengths, name
            repeated = [k for k, v in given.items() if k in values and values[k] == v]
            assert not repeated, (name, budget, repeated)


@pytest.mark.slow
def test_train_composes_what_algo_config_builds():
    """`python train.py algo=<name>` and `algo_config(name)` give the same typed config."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    from algorithms.config import algo_config, registered_names, typed_config

    conf = Path(__file__).resolve().parents[1] / "conf" / "train"
    with initialize_config_dir(config_dir=str(conf), version_base=None):
        for name in registered_names():
            for budget in ("paper", "smoke"):
                composed = compose(config_name="config", overrides=[f"algo={name}", f"budget={budget}"])
                assert typed_config(composed.algo) == algo_config(name, budget), (name, budget)


def test_a_missing_value_names_its_file():
    from algorithms.config import AlgoConfigError, typed_config

    with pytest.raises(AlgoConfigError, match=r"algo.iterations of bc has no value.*budget"):
        typed_config({"name": "bc", **{k: v for k, v in _bc_values().items() if k != "iterations"}})
    with pytest.raises(AlgoConfigError, match=r"did you mean algo.lr\?"):
        typed_config({**_bc_values(), "lrr": 1.0})


def _bc_values() -> dict:
    import dataclasses

    from algorithms.config import algo_config

    return dataclasses.asdict(algo_config("bc"))
