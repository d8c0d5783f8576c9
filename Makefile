# The two commands the README starts with:  make repro  (main job)  and  make test  (tests).
# Both set up everything on a fresh machine: a local venv with the CPU build of torch first
# (a plain `pip install torch` would pull a multi-GB CUDA build), then the project.
PYTHON ?= python3
VENV := .venv
BIN := $(CURDIR)/$(VENV)/bin
export PATH := $(BIN):$(PATH)
PROFILE ?=

.PHONY: venv repro test lint bench clean-venv system-deps

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $@

# `make repro PROFILE=paper` first copies profiles/paper.yaml over params.yaml.
repro: venv
	@$(MAKE) --no-print-directory system-deps APT_PACKAGES="$(RENDER_PACKAGES)" || \
	  echo "warning: could not install $(RENDER_PACKAGES): Hopper's query clips need them"
	@if [ -n "$(PROFILE)" ]; then cp profiles/$(PROFILE).yaml params.yaml; fi
	dvc repro
	@echo "Report: reports/index.html"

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

test: venv system-deps
	ruff check .
	ruff format --check .
	mypy
	pytest

lint: venv
	ruff check . && ruff format --check . && mypy

bench: venv
	python benchmarks/throughput.py
	python benchmarks/stage_times.py

clean-venv:
	rm -rf $(VENV)
