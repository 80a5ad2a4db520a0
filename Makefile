# One command to set up, one to test, one to benchmark.
PY ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install test bench video clean

install:
	@command -v $(PY) >/dev/null || { echo "needs $(PY) (Python 3.11)"; exit 1; }
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[test]'

test:
	MUJOCO_GL=egl WANDB_MODE=disabled $(BIN)/python -m pytest -q tests

bench:
	MUJOCO_GL=egl $(BIN)/python -m bimanual.bench --out outputs/bench/env.json
	$(BIN)/python -m algorithms.bench --out outputs/bench/policies.json

video:
	MUJOCO_GL=egl $(BIN)/python -m bimanual.video --out outputs/videos/pickup.mp4

clean:
	rm -rf outputs/bench .pytest_cache
