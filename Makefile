# uav-torchrl: setup / run / test / bench. Everything goes into .venv; torch is installed first
# (the CPU build; a bare `torch` requirement would pull a multi-GB CUDA build).
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH_VERSION ?= 2.13.0
STAMP := $(VENV)/.installed

.PHONY: setup run eval baseline test test-all bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "torch==$(TORCH_VERSION)"
	$(BIN)/python -m pip install -q -e ".[dev,export,wandb,mlflow]"
	touch $(STAMP)

run: setup    # trains PPO-PointNet with the default recipe (conf/train.yaml) into runs/<date>/<time>-train/
	$(BIN)/uav-train

eval: setup   # the shipped checkpoint, the race's evaluation: 100 episodes, start and gate jitter, rival on
	$(BIN)/uav-eval checkpoint=checkpoints/ppo_pointnet_soccer_easy.pt episodes=100 \
	    env.start_jitter.position_m=0.5 env.start_jitter.yaw_deg=10 env.gate_jitter.position_m=0.3

baseline: setup   # the baseline planner, one evaluated lap
	$(BIN)/uav-eval checkpoint=baseline episodes=1

test: setup
	$(BIN)/python -m pytest -q

test-all: setup
	$(BIN)/python -m pytest -q -m "slow or not slow"

bench: setup
	$(BIN)/uav-bench

clean:
	rm -rf $(VENV) build *.egg-info
