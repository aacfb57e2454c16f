# Two commands for a fresh machine: `make demo` and `make test`.
# Both create .venv when missing and install every distribution of the repo in
# editable mode; the install is skipped when no pyproject changed.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.t2r-installed
DISTS := $(sort $(dir $(wildcard adapters/*/pyproject.toml llm_backends/*/pyproject.toml retrievers/*/pyproject.toml plugins/*/pyproject.toml)))
export OMP_NUM_THREADS ?= 1
export MUJOCO_GL ?= egl
export LITELLM_LOCAL_MODEL_COST_MAP ?= True
export LITELLM_OFFLINE_MODE ?= true
export HF_HUB_OFFLINE ?= 1
export TOKENIZERS_PARALLELISM ?= false
export ANONYMIZED_TELEMETRY ?= False

.PHONY: install test demo lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

$(STAMP): $(PY) pyproject.toml $(addsuffix pyproject.toml,$(DISTS))
	@# torch first, pinned: a bare `torch` would pull a multi-GB CUDA build
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q setuptools wheel
	$(PY) -m pip install -q -e ".[test]" $(addprefix -e ,$(DISTS))
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q -p no:cacheprovider tests

lint: $(STAMP)
	$(VENV)/bin/ruff check .

demo: $(STAMP)
	$(VENV)/bin/t2r run mujoco/hopper-move-forward --llm library

clean:
	rm -rf $(VENV) runs .pytest_cache
