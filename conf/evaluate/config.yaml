# Its own config directory (so that `env=` is a plain value, not train.py's env group).
# `python evaluate.py run=<run dir> [ckpt=best|last] [rollouts=N] [seed=S] [env=<level>]
#  [eval.starts=train|val] [eval.workers=W] [device=...] [name=...]`: evaluate a saved policy of a run again.
# `python evaluate.py policy=<module:factory> [env=<level>] [rollouts=N] [seed=S] [label=...]
#  [demos=N] [budget=...] [out=...]`: score a policy trained elsewhere under the protocol.
defaults:
  - override hydra/job_logging: stdout
  - _self_

run: null         # a run directory of train.py (holds config.yaml and policy/ / checkpoint.pt)
policy: null      # or a policy trained elsewhere, `module:factory` (factory() -> reset(n), act(obs)),
                  # or `lerobot:<pretrained_model folder>` (a LeRobot policy; needs the interop venv);
                  # give run= or policy=, not both
ckpt: best        # best: the policy of the best evaluation (policy/) | last: checkpoint.pt
rollouts: null    # null: the run's eval.rollouts
seed: null        # null: the run's seed (then the best evaluation is reproduced exactly)
env: null         # null: the run's noise level; or another level (robustness transfer)
device: null           # null: the run's own device (CPU when this machine has no CUDA)
name: null        # file name under <run>/eval/; null: from the settings
# policy= only: what its record says and where it goes
label: null       # the algorithm's name in the tables; null: the factory's name
demos: 200        # how many of the benchmark's expert demos it was trained on (its column)
budget: external  # the table it sits in (e.g. cpu, beside the six at budget=cpu)
out: null         # the record's folder; null: outputs/runs/external/<label>/<env>/<budget>/demos<N>_seed<S>
eval:
  starts: null    # null: the run's eval.starts | train | val
  workers: null   # processes that step the rollouts; null: the run's eval.workers (1 if it has none)

hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
