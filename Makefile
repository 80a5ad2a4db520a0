# Two commands do everything on a fresh machine: `make test` and `make train`. Each first sets
# up .venv when it is missing or older than pyproject.toml (the stamp records the last install).
PY ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test train bench video report dashboard clean

$(STAMP): pyproject.toml
	@command -v $(PY) >/dev/null || { echo "needs $(PY) (Python 3.11)"; exit 1; }
	$(BIN)/python -c "" 2>/dev/null || { rm -rf $(VENV); $(PY) -m venv $(VENV); }
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	MUJOCO_GL=egl WANDB_MODE=disabled $(BIN)/python -m pytest -q tests

# the main job on its embedded defaults: BC, zero noise, 200 demos, budget=paper, seed 0
train: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python train.py

bench: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m bimanual.bench --out outputs/bench/env.json
	$(BIN)/python -m algorithms.bench --out outputs/bench/policies.json

# the paper's tables and figures from every finished run under outputs/runs
report: $(STAMP)
	$(BIN)/python -m sweeps.report runs=outputs/runs out=outputs/report

# TensorBoard over outputs/runs and optuna-dashboard over outputs/optuna/*.db, until Ctrl-C
dashboard: $(STAMP)
	$(BIN)/python -m sweeps.dashboard

video: $(STAMP)
	MUJOCO_GL=egl $(BIN)/python -m bimanual.video --out outputs/videos/pickup.mp4

clean:
	rm -rf outputs/bench .pytest_cache
