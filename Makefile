# The two commands the README starts with:  make repro  (main job)  and  make test  (tests).
# Both set up everything on a fresh machine: a local venv with the CPU build of torch first
# (a plain `pip install torch` would pull a multi-GB CUDA build), then the project.
PYTHON ?= python3
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
export PATH := $(BIN):$(PATH)
PROFILE ?=
JOBS ?= 2
# The one torch pin lives in pyproject.toml; it is installed first, alone, from the CPU build.
TORCH := $(shell sed -n 's/^ *"\(torch==[0-9.]*\)".*/\1/p' pyproject.toml)

.PHONY: venv repro test test-cluster lint bench clean-venv system-deps

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet $(TORCH)
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $@

# `make repro` runs params.yaml (the default profile) in the workspace, JOBS matrix items at a time
# (prefpipe repro: DVC still decides what is stale and records dvc.lock). `make repro PROFILE=paper`
# runs profiles/paper.yaml (an overlay on params.yaml) as the DVC experiment "paper" in a temporary
# workspace: no tracked file changes; `dvc exp show` compares the profiles' params and metrics.
repro: venv
	@$(MAKE) --no-print-directory system-deps APT_PACKAGES="$(RENDER_PACKAGES)" || \
	  echo "warning: could not install $(RENDER_PACKAGES): Hopper's query clips need them"
	@$(MAKE) --no-print-directory dvc-plots || \
	  echo "warning: no npm: dvc plots show will say Vega is missing (make dvc-plots)"
ifeq ($(PROFILE),)
	prefpipe repro --jobs $(JOBS)
	@echo "Report: reports/index.html"
else
	python -m prefpipe.profiles $(PROFILE)
	@echo "Experiment $(PROFILE): dvc exp show; its outputs: dvc exp apply $(PROFILE)"
endif

# Debian packages: headless Chromium for the labelling-page test, Mesa's EGL and OpenGL for
# MuJoCo's offscreen rendering (Hopper's query clips).
RENDER_PACKAGES := libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri
APT_PACKAGES ?= $(RENDER_PACKAGES) chromium chromium-driver

system-deps:
	@missing=$$(for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	fi

# Two pytest workers, a test file each at a time (--dist loadfile): the end-to-end files run
# side by side with the rest. PYTEST_WORKERS=0 runs them in this process.
PYTEST_WORKERS ?= 2
test: venv system-deps
	ruff check .
	ruff format --check .
	mypy
	pytest -n $(PYTEST_WORKERS) --dist loadfile

# The cluster tests (tests/cluster, which make test leaves out; 10-20 min on two cores): a real
# single-host Slurm cluster (.ci/slurm.sh: munge, MariaDB + slurmdbd, slurmctld, two slurmd) and
# a two-node Ray cluster that the tests start. Stops the Slurm cluster whatever the tests do.
CLUSTER_PACKAGES := slurm-wlm slurmdbd mariadb-server munge
SLURM_DIR ?= $(or $(TMPDIR),/tmp)/prefpipe-slurm
test-cluster: venv
	@$(MAKE) --no-print-directory system-deps APT_PACKAGES="$(CLUSTER_PACKAGES) $(RENDER_PACKAGES)"
	pip install --quiet -e ".[dev,ray,slurm]"
	SLURM_DIR=$(SLURM_DIR) .ci/slurm.sh up
	SLURM_CONF=$(SLURM_DIR)/slurm.conf PREFPIPE_CLUSTER_TESTS=required \
	  pytest tests/cluster -m cluster -s --basetemp=$(CURDIR)/.prefpipe/cluster-tests; \
	  rc=$$?; SLURM_DIR=$(SLURM_DIR) .ci/slurm.sh down; exit $$rc

lint: venv
	ruff check . && ruff format --check . && mypy

bench: venv
	python benchmarks/throughput.py
	python benchmarks/stage_times.py

clean-venv:
	rm -rf $(VENV)

# Vega, Vega-Lite and vega-embed for `dvc plots show` offline: dvc_plots/template.html (DVC's
# plots.html_template) loads them from dvc_plots/node_modules, versions pinned in
# dvc_plots/package-lock.json. Without them the plots page says what to run.
.PHONY: dvc-plots
dvc-plots: dvc_plots/node_modules/.package-lock.json

dvc_plots/node_modules/.package-lock.json: dvc_plots/package.json dvc_plots/package-lock.json
	@command -v npm >/dev/null || { echo "npm not found: install Node.js and npm"; exit 1; }
	npm ci --prefix dvc_plots --no-audit --no-fund --ignore-scripts
	touch $@
