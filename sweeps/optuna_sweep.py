"""Hyperparameter search as a Hydra sweeper on Optuna's ask/tell API (`hydra/sweeper=bimanual_optuna`,
selected by `hparams_search=<algo>`; Hydra reaches it through the light plugin
`hydra_plugins.bimanual_sweeper.optuna_sweeper`).

Why our own and not `hydra-optuna-sweeper`: its last release pins optuna<3 (it installs only
with `--no-deps`, and optuna 2's sqlite storage breaks on SQLAlchemy 2), and the paper's grids
need what it cannot express: layer count x width as two parameters of one list
(`hidden: [512, 512, 512]`), a study that continues to a fixed number of trials when rerun, and
trials of a killed sweep that are failed and retried instead of left running forever.

A study is a set of training runs. Each trial is one `train.py` job whose Hydra overrides are
the sampled values plus `study=<name> trial=<n> seed=<seed + n>` (so repeated parameter sets are
independent replicates, which `sweeps.hp_analysis` scores by mean - SEM), and whose return
value, the run's best evaluation return, is the objective. Its run directory is
`hydra.sweep.dir/trial<n>`. While jobs run, the sweeper records a heartbeat for each of its
trials; when the sweep is killed, the next invocation finds those trials stale, marks them
failed and re-enqueues their parameters, and the retry resumes the killed run's checkpoint
(same directory, same seed). A study remembers the fixed settings it was started with and
refuses to continue under other ones.

Several workers (sweeps on one machine or on many) share a study through one storage. Counting
the study's trials and asking for new ones happens under `sweeps.study.StudyLock`, so together
they never start more than `n_trials`: a server-side advisory lock on PostgreSQL (any number of
machines), a file lock otherwise (sqlite: beside the database; other RDBs: this machine only).
"""
from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import Any

import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from omegaconf import DictConfig, OmegaConf
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from sweeps.study import (SearchSpaceError, StudyLock, differing, fixed_settings, make_sampler,
                          open_storage, parse_space, quiet_heartbeats, redact, trial_overrides)

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------ sweeper
class StudySweeper(Sweeper):
    def __init__(self, study_name: str, storage: str, direction: str, n_trials: int, n_jobs: int,
                 heartbeat_s: int, grace_s: int, max_retry: int, sampler, params, widths):
        self.study_name, self.url, self.direction = study_name, storage, direction
        self.n_trials, self.n_jobs = int(n_trials), int(n_jobs)
        self.heartbeat_s, self.grace_s, self.max_retry = int(heartbeat_s), int(grace_s), int(max_retry)
        self.sampler_cfg = sampler
        self.params = OmegaConf.to_container(params) if OmegaConf.is_config(params) else dict(params)
        self.widths = OmegaConf.to_container(widths) if OmegaConf.is_config(widths) else dict(widths)
        if self.n_trials < 1 or self.n_jobs < 1:
            raise SearchSpaceError(f"hydra.sweeper.n_trials={n_trials} and n_jobs={n_jobs} must be >= 1")
        if direction not in ("maximize", "minimize"):
            raise SearchSpaceError(f"hydra.sweeper.direction={direction!r}; valid: maximize, minimize")

    def setup(self, *, hydra_context, task_function, config: DictConfig) -> None:
        from hydra.core.plugins import Plugins

        self.hydra_context, self.config = hydra_context, config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config)

    # one study, continued until it holds n_trials finished trials
    def sweep(self, arguments: list[str]) -> Any:
        choices = self.config.hydra.runtime.choices
        if choices.get("hparams_search") not in (None, choices.get("algo")):
            raise SearchSpaceError(f"hparams_search={choices.get('hparams_search')} is the search "
                                   f"space of another algorithm than algo={choices.get('algo')}; "
                                   f"pass only hparams_search=<algo> (it selects the algorithm)")
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        dists, widths, fixed = parse_space(self.params, self.widths, arguments, parser)
        if not dists and not widths:
            raise SearchSpaceError("the search space is empty: select one with "
                                   "hparams_search=<algo> (conf/train/hparams_search/)")
        for w in widths:
            dists[f"{w.key}.layers"], dists[f"{w.key}.units"] = w.layers, w.units
        identity = fixed_settings(self.config, set(dists) | {w.key for w in widths})
        lock = StudyLock(self.url, self.study_name)  # PostgreSQL: server-side, across machines
        with lock:  # workers starting together would race to create one database's tables
            storage = open_storage(self.url, self.heartbeat_s, self.grace_s, self.max_retry)
            study = self.open_study(storage, identity)
        sweep_dir = Path(self.config.hydra.sweep.dir)
        sweep_dir.mkdir(parents=True, exist_ok=True)
        base_seed = int(self.config.seed)
        log.info("study %s in %s: %d of %d trials finished", self.study_name, redact(self.url),
                 self.finished(study), self.n_trials)
        job_idx = 0
        while True:
            with lock, quiet_heartbeats():
                optuna.storages.fail_stale_trials(study)  # trials of a killed sweep: retried
                room = self.n_trials - self.finished(study) - self.running(study)
                trials = [study.ask(dists) for _ in range(min(self.n_jobs, max(room, 0)))]
            if not trials:
                break
            batch = []
            for t in trials:
                with quiet_heartbeats():
                    slot = RetryHeartbeatStaleTrialCallback.retried_trial_number(
                        study._storage.get_trial(t._trial_id))
                slot = t.number if slot is None else slot  # a retry resumes the killed run's dir
                seed = base_seed + slot
                t.set_user_attr("seed", seed)
                t.set_user_attr("run_dir", str(sweep_dir / f"trial{slot}"))
                batch.append(fixed + trial_overrides(t.params, widths)
                             + [f"study={self.study_name}", f"trial={slot}", f"seed={seed}"])
            self.validate_batch_is_legal(batch)
            with Heartbeat(storage, [t._trial_id for t in trials], self.heartbeat_s):
                results = self.launcher.launch(batch, initial_job_idx=job_idx)
            job_idx += len(batch)
            for t, r in zip(trials, results):
                if r.status == JobStatus.COMPLETED and isinstance(r.return_value, (int, float)):
                    study.tell(t, float(r.return_value))
                else:
                    err = r._return_value if r.status == JobStatus.FAILED else r.return_value
                    t.set_user_attr("failure", f"{type(err).__name__}: {err}"[:1000])
                    study.tell(t, state=TrialState.FAIL)
                    log.warning("trial %d failed: %s", t.number, err)
        self.write_summary(study, sweep_dir)
        return study

    def open_study(self, storage: RDBStorage, identity: dict) -> optuna.Study:
        sampler = make_sampler(self.sampler_cfg)  # validates the name before touching storage
        study = optuna.create_study(study_name=self.study_name, storage=storage, sampler=sampler,
                                    direction=self.direction, load_if_exists=True)
        study.sampler = make_sampler(self.sampler_cfg, offset=len(study.trials))
        saved = study.user_attrs.get("settings")
        if saved is None:
            study.set_user_attr("settings", identity)
        elif saved != identity:
            diff = differing(saved, identity)
            raise SearchSpaceError(
                f"study {self.study_name} in {redact(self.url)} was started with other settings "
                f"(differs in: {', '.join(diff[:8])}); continue it with its own settings, or start "
                f"another with hydra.sweeper.study_name=<name> (and a storage of its own)")
        if study.direction.name.lower() != self.direction:
            raise SearchSpaceError(f"study {self.study_name} is a {study.direction.name.lower()} "
                                   f"study; hydra.sweeper.direction={self.direction}")
        return study

    @staticmethod
    def finished(study: optuna.Study) -> int:
        """Completed trials plus those that failed on their own (stale ones are retried)."""
        trials = study.get_trials(deepcopy=False)
        return sum(t.state == TrialState.COMPLETE or t.state == TrialState.PRUNED
                   or (t.state == TrialState.FAIL and "failure" in t.user_attrs) for t in trials)

    @staticmethod
    def running(study: optuna.Study) -> int:
        """Trials other workers (or this one) run now; waiting ones (retries) are asked first."""
        return len(study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)))

    def write_summary(self, study: optuna.Study, sweep_dir: Path) -> None:
        from bimanual.files import write_text_atomic  # lazy: importing bimanual loads torch
        done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        summary = {"study": self.study_name, "storage": redact(self.url),
                   "direction": self.direction,
                   "trials": len(study.trials), "complete": len(done),
                   "failed": sum(t.state == TrialState.FAIL for t in study.trials)}
        if done:
            best = study.best_trial
            summary.update(best_value=best.value, best_trial=best.number, best_params=best.params)
            log.info("best of %d trials: %.3f (trial %d) %s", len(done), best.value, best.number,
                     best.params)
        write_text_atomic(sweep_dir / "optimization_results.yaml",
                          OmegaConf.to_yaml(OmegaConf.create(summary)))


class Heartbeat:
    """Records a heartbeat for the given trials every `interval` seconds while a batch runs."""

    def __init__(self, storage: RDBStorage, trial_ids: list[int], interval: int):
        self.storage, self.ids, self.interval = storage, trial_ids, interval
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.beat, daemon=True)

    def beat(self) -> None:
        while True:
            for i in self.ids:
                self.storage.record_heartbeat(i)
            if self.stop.wait(self.interval):
                return

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join()
