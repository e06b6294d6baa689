# Two commands: `make run` (the main job) and `make test` (the whole suite). Both set up .venv when missing.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: run test lint bench clean-venv

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "Installing torch first (pip takes the wheels from this machine's disk), then the project..."
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "torch==2.14.1" "torchvision==0.29.1"
	$(PY) -m pip install -q -e ".[test]"
	@touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/harvestsim evaluate --agent bfl --scenario polytunnel --obs confusion --episodes 5 --seed 0

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check . || true

bench: $(STAMP)
	$(PY) benchmarks/env_step.py

clean-venv:
	rm -rf $(VENV)
