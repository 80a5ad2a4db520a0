# Two commands do everything on a fresh machine: `make test` and `make train`. Each first sets
# up the venv when it is missing or older than pyproject.toml / requirements.lock (the stamp
# records the last install), from the lock, so every machine gets the same versions.
# PY=python3.12 works too (its own venv, .venv-python3.12).
# `make wheelhouse PY=3.12`: a bare version names the Python the wheels are for; they are
# downloaded by the project's own venv (.venv), so no venv of that Python is needed.
PY ?= python3.11
WHEEL_PY := $(filter 3.%,$(PY))
HOST_PY := $(if $(WHEEL_PY),python3.11,$(PY))
VENV ?= $(if $(filter python3.11,$(HOST_PY)),.venv,.venv-$(notdir $(HOST_PY)))
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WHEELS ?= wheelhouse

.PHONY: install lock test test-fast test-interop train bench bench-peer video report dashboard clean wheelhouse install-offline gpu-check

$(STAMP): pyproject.toml requirements.lock
	@command -v $(HOST_PY) >/dev/null || { echo "needs $(HOST_PY) (Python 3.11 or 3.12)"; exit 1; }
	$(BIN)/python -c "" 2>/dev/null || { rm -rf $(VENV); $(HOST_PY) -m venv $(VENV); }
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -r requirements.lock
	$(BIN)/python -m pip install --no-deps -e .
	touch $(STAMP)

# re-resolve pyproject.toml's ranges and pin the result (after changing a dependency)
lock:
	$(BIN)/python -m pip install -e '.[test]'
	$(BIN)/python tools/wheelhouse.py lock

# the wheels a GPU node with its own PyTorch lacks (algorithm stack; SIM=1 adds the simulator
# stack), for Python $(PY) (a version: 3.12; default: the venv's), into $(WHEELS)/py<version>/,
# downloaded and checked by the project's venv; then `make install-offline` on the node
wheelhouse: $(STAMP)
	$(BIN)/python tools/wheelhouse.py download $(if $(WHEEL_PY),--python $(WHEEL_PY)) --out $(WHEELS) $(if $(SIM),--simulator)

# on a node without a package index, with its own PyTorch: a venv of the node's Python that
# sees its torch (--system-site-packages), the algorithm stack from $(WHEELS)/, nothing else;
# later targets (gpu-check) then run in it with the same PY. TARGET=<folder>: install the
# stack into that folder with $(PY) instead (no venv)
install-offline:
ifdef TARGET
	$(PY) tools/wheelhouse.py install --out $(WHEELS) --target $(TARGET)
else
	$(PY) -m venv --system-site-packages $(VENV)
	$(BIN)/python tools/wheelhouse.py install --out $(WHEELS)
	touch $(STAMP)
endif

install: $(STAMP)

test: $(STAMP)
	WANDB_MODE=disabled $(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=25 -m "not interop" tests

# the suite without the tests marked slow (subprocess runs, worker processes, learning checks,
# downloads): about a minute and a half on two cores
test-fast: $(STAMP)
	WANDB_MODE=disabled $(BIN)/python -m pytest -q -m "not slow and not interop" tests

# the tests marked interop: LeRobot 0.7.1 loads our LeRobot export, trains on it and evaluates the task, in the
# interop venv (.venv-lerobot: Python 3.12, LeRobot beside this project; built on first use by
# tests/interop/lerobot_venv.py: a few GB, network-bound)
test-interop: $(STAMP)
	WANDB_MODE=disabled $(BIN)/python -m pytest -q -m interop tests/interop

# our ACT and Diffusion against LeRobot's at matched sizes, one thread each, alternated in one
# process of the interop venv (outputs/bench/peer.json)
bench-peer: $(STAMP)
	HF_HUB_OFFLINE=1 "$$($(BIN)/python tests/interop/lerobot_venv.py)" -m algorithms.peer_bench --out outputs/bench/peer.json

# the main job on its embedded defaults: BC, zero noise, 200 demos, budget=paper, seed 0
train: $(STAMP)
	$(BIN)/python train.py

bench: $(STAMP)
	$(BIN)/python -m bimanual.bench --out outputs/bench/env.json
	$(BIN)/python -m algorithms.bench --out outputs/bench/policies.json
	$(BIN)/python -m algorithms.bench --draws --out outputs/bench/draws.json
	$(BIN)/python -m algorithms.collection_bench --out outputs/bench/collection.json
	$(BIN)/python -m algorithms.gail_bench --out outputs/bench/gail.json
	$(BIN)/python -m bimanual.startup_bench --out outputs/bench/startup.json
	$(BIN)/python -m algorithms.numerics_bench --out outputs/bench/numerics.json

# the six algorithms on one GPU: training fp32/bf16, determinism, cross-device acting, resume,
# throughput and a paper-run projection (outputs/bench/gpu.json); without CUDA it says so
gpu-check: $(STAMP)
	$(BIN)/python -m algorithms.gpu_check --out outputs/bench/gpu.json

# the paper's tables and figures from every finished run under outputs/runs
report: $(STAMP)
	$(BIN)/python -m sweeps.report runs=outputs/runs out=outputs/report

# TensorBoard over outputs/runs and optuna-dashboard over outputs/optuna/*.db, until Ctrl-C
dashboard: $(STAMP)
	$(BIN)/python -m sweeps.dashboard

video: $(STAMP)
	$(BIN)/python -m bimanual.video --out outputs/videos/pickup.mp4

clean:
	rm -rf outputs/bench .pytest_cache
