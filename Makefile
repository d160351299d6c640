# Entry points: `make repro` (run the DVC pipeline on params.yaml) and `make test` (run the tests).
# Both set up .venv first; re-running is cheap (a stamp file tracks pyproject.toml).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

# Headless MuJoCo rendering through EGL (software llvmpipe when there is no GPU). The library never
# sets this itself (design §S rule 9); the entry points do.
export MUJOCO_GL := egl

VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Python used to create the venv; override with `make venv PYTHON=/path/to/python3.11`.
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3 2>/dev/null)
TORCH := torch==2.13.0
# Extra pip arguments for the torch step, e.g. TORCH_PIP_ARGS='--index-url https://download.pytorch.org/whl/cpu'
# on a machine without the local CPU wheel (otherwise PyPI serves the multi-GB CUDA build).
TORCH_PIP_ARGS ?=
PYTEST_ARGS ?=
# pytest-xdist processes (the suite uses ~1.2 of 2 cores run serially); 0 runs the tests in one process
PYTEST_WORKERS ?= 2
# Stage commands in dvc.yaml call `python ...`: put the venv first on PATH so they get its interpreter.
VENV_PATH := PATH="$(CURDIR)/$(VENV)/bin:$$PATH"

EGL_APT := apt-get update && apt-get install -y libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglvnd0 libopengl0

.PHONY: help venv check-egl repro data-scale triple-faucet appearance-replans noisy-backgrounds door latent power test bench ui clean

help:
	@echo "make repro      set up .venv, check EGL rendering, run 'dvc repro' on params.yaml"
	@echo "make data-scale the data-scale ablation (experiments/data_scale/dvc.yaml), then the report"
	@echo "make triple-faucet  three faucets in sequence, retrieval over dataset sizes (experiments/triple_faucet/dvc.yaml), then the report"
	@echo "make appearance-replans  ours vs avdc replanning on an unseen object appearance (experiments/appearance/dvc.yaml), then the report"
	@echo "make noisy-backgrounds  replanning on noisy backgrounds by rejection distance (experiments/noisy/dvc.yaml), then the report"
	@echo "make latent         the latent-context baselines HiP-MDP / PEARL, -AC and -ISE (experiments/latent/dvc.yaml), then the report"
	@echo "make power          Table 1's pairs at a larger T on fresh seeds, push bar by default (experiments/power/dvc.yaml), then the report"
	@echo "make door           the push-or-pull door: videos, Action Module, joint model, replanning (experiments/door/dvc.yaml)"
	@echo "make test       set up .venv, check EGL rendering, run pytest (PYTEST_ARGS='-m \"not slow\"' ...)"
	@echo "make venv       create .venv (Python 3.11) and install the package with its test extra"
	@echo "make check-egl  check that MuJoCo can render headless with MUJOCO_GL=egl"
	@echo "make bench      run the benchmarks (writes reports/bench/*.json)"
	@echo "make ui         serve the MLflow store on http://127.0.0.1:5000 (prints each experiment's runs-list URL)"
	@echo "make clean      remove Python caches (keeps .venv, data/, mlflow.db)"

venv: $(STAMP)

$(STAMP): pyproject.toml
	@if [ ! -x "$(VPY)" ]; then \
	  if [ -z "$(PYTHON)" ]; then echo "error: no python3.11 or python3 on PATH" >&2; exit 1; fi; \
	  if ! "$(PYTHON)" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then \
	    echo "error: $(PYTHON) is Python $$("$(PYTHON)" -c 'import platform; print(platform.python_version())'); this project needs 3.11 (make venv PYTHON=/path/to/python3.11)" >&2; \
	    exit 1; \
	  fi; \
	  echo "creating $(VENV) with $(PYTHON)"; \
	  "$(PYTHON)" -m venv "$(VENV)"; \
	fi
	@if ! "$(VPY)" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then \
	  echo "error: $(VENV) is not a Python 3.11 venv; remove it and re-run make venv" >&2; exit 1; \
	fi
# torch first and alone: resolved by another package it would pull a CUDA build.
	"$(VPY)" -m pip install $(TORCH_PIP_ARGS) "$(TORCH)"
	"$(VPY)" -m pip install -e '.[test]'
	@touch "$@"

check-egl: venv
	@if ! "$(VPY)" -c "import mujoco; r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8); r.close()"; then \
	  echo "" >&2; \
	  echo "error: MuJoCo cannot render with MUJOCO_GL=egl. Install the EGL/GL libraries (Debian/Ubuntu):" >&2; \
	  echo "  $(EGL_APT)" >&2; \
	  exit 1; \
	fi
	@echo "EGL rendering ok"

repro: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro

# The data-scale ablation (params data_scale): its own pipeline, never part of `dvc repro`; the report
# reads its results without a declared dep (which would put them upstream of the default pipeline), so
# it is rerun here.
data-scale: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/data_scale/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# Three faucets in sequence (params triple_faucet, issue 23): its own pipeline as data-scale's, then the report.
triple-faucet: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/triple_faucet/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# Ours vs avdc replanning on an unseen appearance (params appearance_replans, issue 23): its own pipeline,
# downstream of the default one (it pairs with the evaluate stage's trials), then the report.
appearance-replans: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/appearance/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# Replanning on noisy backgrounds by rejection distance (params noisy_backgrounds, issue 24): its own
# pipeline, downstream of the default one, then the report.
noisy-backgrounds: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/noisy/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# The push-or-pull door (params door, issue 24 part 2): its own pipeline (the joint model reads the default
# pipeline's data), then the report (its appendix key `door`).
door: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/door/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# The latent-context baselines (params latent, issue 25): their own pipeline, downstream of the default one
# (paired with the evaluate stage's ours), then the report (its appendix key `latent_context`).
latent: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/latent/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# Table 1's pairs at a larger T on fresh seeds (params power): their own pipeline, downstream of the default
# one (its model, and Table 1's records beside), then the report (its appendix key `power`).
power: venv check-egl
	$(VENV_PATH) "$(VENV)/bin/dvc" repro experiments/power/dvc.yaml
	$(VENV_PATH) "$(VENV)/bin/dvc" repro --force --single-item report

# pytest's own exit code is make's: 1 on failures, 5 when no test was collected.
test: venv check-egl
	$(VENV_PATH) "$(VPY)" -m pytest -q -n $(PYTEST_WORKERS) --dist worksteal $(PYTEST_ARGS)

bench: venv check-egl
	$(VENV_PATH) "$(VPY)" benchmarks/envs.py --out reports/bench/envs.json
	$(VENV_PATH) "$(VPY)" benchmarks/model.py --out reports/bench/model.json

# MLflow 3 opens an experiment on its GenAI overview unless the URL asks for the runs list
# (?workflowType=machine_learning): `python -m ise.tracking` prints those URLs first.
ui: venv
	"$(VPY)" -m ise.tracking
	MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false "$(VENV)/bin/mlflow" ui --backend-store-uri sqlite:///mlflow.db --default-artifact-root ./mlartifacts --workers 1

clean:
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -print0 | xargs -0 rm -rf
	rm -rf .pytest_cache *.egg-info
