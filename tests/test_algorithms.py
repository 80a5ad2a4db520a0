"""Algorithm pieces: the elastic net shrinks weights; DAgger aggregates expert labels."""
import numpy as np
import torch

from algorithms.common.base import Context
from algorithms.common.evaluation import evaluation_steps
from algorithms.common.networks import GaussianPolicy, add_elastic_net_grad_, elastic_net
from algorithms.common.normalizers import Normalizer
from bimanual import make_env
from bimanual.expert import PathInsertionExpert
from bimanual.sim import Simulation
from bimanual.task import QuadInsert


def test_elastic_net_really_shrinks_weights():
    torch.manual_seed(0)
    p = GaussianPolicy(36, 18, [64, 64])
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
    assert torch.allclose(Normalizer(36, "none").fit(x)(x), x)


class _Data:
    def __init__(self, obs):
        self.data = {"observation": obs}


def test_dagger_aggregate_grows_with_expert_labels(demos, cfg):
    from omegaconf import OmegaConf

    from algorithms.dagger import DAgger

    def make_train_env(n):
        return make_env(cfg, num_envs=n, horizon=40, demos=demos, expert_labels=True)

    acfg = OmegaConf.create(dict(rounds=2, rollouts_per_round=2, epochs=1, max_updates_per_round=None, batch_size=32, lr=5e-5,
                                 hidden=[32, 32], activation="tanh", obsnorm="none", beta0=1.0,
                                 beta_decay=0.95, l1=0.0, l2=0.0, deterministic_eval=False))
    ctx = Context(dataset=_Data(torch.randn(100, 36)), env_cfg=cfg, make_train_env=make_train_env,
                  seed=0, log=lambda m, s: None)
    algo = DAgger(acfg, ctx)
    assert len(algo.collect(0)) == 80  # 2 rollouts x 40 steps
    algo.train_until(1)
    n1 = len(algo.agg_obs)
    algo.train_until(2)
    assert n1 == 80 and len(algo.agg_obs) == 160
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
    from omegaconf import OmegaConf

    from algorithms.dagger import DAgger

    acfg = OmegaConf.create(dict(rounds=1, rollouts_per_round=1, epochs=1, max_updates_per_round=None, batch_size=32, lr=5e-5,
                                 hidden=[16], activation="tanh", obsnorm="none", beta0=1.0,
                                 beta_decay=0.95, l1=0.0, l2=0.0, deterministic_eval=False))
    ctx = Context(dataset=_Data(torch.randn(10, 36)), env_cfg=cfg,
                  make_train_env=lambda n: make_env(cfg, num_envs=n, horizon=30, demos=demos,
                                                    expert_labels=True),
                  seed=0, log=lambda m, s: None)
    algo = DAgger(acfg, ctx)
    env = ctx.make_train_env(1)
    from torchrl.collectors import Collector
    from tensordict.nn import TensorDictModule
    from algorithms.dagger import _BetaMixture
    module = TensorDictModule(_BetaMixture(algo, 1.0), in_keys=["observation", "expert_action"],
                              out_keys=["action"])
    batch = next(iter(Collector(env, module, frames_per_batch=30, total_frames=30,
                                     auto_register_policy_transforms=False)))
    assert torch.allclose(batch["action"], batch["expert_action"], atol=1e-6)


def test_dagger_with_beta_below_one_stores_the_expert_label(demos, cfg):
    from omegaconf import OmegaConf

    from algorithms.dagger import DAgger

    acfg = OmegaConf.create(dict(rounds=1, rollouts_per_round=2, epochs=1, max_updates_per_round=None,
                                 batch_size=32, lr=5e-5, hidden=[16], activation="tanh",
                                 obsnorm="none", beta0=0.5, beta_decay=0.95, l1=0.0, l2=0.0,
                                 deterministic_eval=False))
    ctx = Context(dataset=_Data(torch.randn(10, 36)), env_cfg=cfg,
                  make_train_env=lambda n: make_env(cfg, num_envs=n, horizon=30, demos=demos,
                                                    expert_labels=True),
                  seed=0, log=lambda m, s: None)
    algo = DAgger(acfg, ctx)
    seen = []
    collect = algo.collect
    algo.collect = lambda r: seen.append(collect(r)) or seen[-1]
    algo.train_until(1)
    batch = seen[0]
    assert torch.equal(algo.agg_obs, batch["observation"])
    assert torch.equal(algo.agg_act, batch["expert_action"])
    # the executed actions were the mixture, measurably different from the labels
    assert (batch["action"] - batch["expert_action"]).abs().mean() > 0.05
