# The README's two commands, plus benchmark targets. Everything runs inside .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test test-all lint bench

$(BIN)/python:
	$(PY) -m venv $(VENV)

demo: $(BIN)/python
	$(BIN)/pip install -q -e ".[train]" && $(BIN)/python -m navseg_keras.train

test: $(BIN)/python
	$(BIN)/pip install -q -e ".[dev]" && $(BIN)/python -m pytest

test-all: $(BIN)/python
	$(BIN)/python -m pytest -m ""

lint:
	$(BIN)/ruff check navseg_keras tests bench experiments

bench:
	$(BIN)/python bench/latency.py
