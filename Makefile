# The README's two commands, plus benchmark targets. Everything runs inside .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test test-all test-arm64 lint bench

$(BIN)/python:
	$(PY) -m venv $(VENV)

demo: $(BIN)/python
	$(BIN)/pip install -q -e ".[train]" && $(BIN)/python -m navseg_keras.train

test: $(BIN)/python
	$(BIN)/pip install -q -e ".[dev]" && $(BIN)/python -m pytest

# Opt-in: tests/lite in an arm64 Debian root under qemu-user (root; qemu-user-static, binfmt-support, debootstrap).
test-arm64:
	bash .ci/test_arm64.sh

test-all: $(BIN)/python
	$(BIN)/pip install -q -e ".[dev]" && $(BIN)/python -m pytest -m ""

lint:
	$(BIN)/ruff check navseg_keras tests bench experiments

bench:
	$(BIN)/python bench/latency.py
