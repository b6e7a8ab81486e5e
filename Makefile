# piste: two commands do everything on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV        := .venv
PY          := $(VENV)/bin/python
PIP_STAMP   := $(VENV)/.requirements.stamp
NATIVE_STAMP:= $(VENV)/.native.stamp
MUJOCO_DIR  := .mujoco/lib
MUJOCO_LINK := $(MUJOCO_DIR)/libmujoco.so
# Debian packages: headless rendering (OSMesa), what the Rust crates link, chromium, the headless
# browser tests/test_report.py drives (tests/browser.py) to open report.html as a reader would, and a
# virtual X display with Mesa's GL (xvfb, x11-utils, libgl1-mesa-dri) on which tests/test_video.py
# opens `piste watch`'s viewer window.
APT_PACKAGES := libosmesa6 pkg-config patchelf chromium xvfb x11-utils libgl1-mesa-dri libglx-mesa0
RUST_SOURCES := $(shell find Cargo.toml Cargo.lock .cargo rules sim ipc bindings -path '*/target' -prune -o -path 'rules/fuzz' -prune -o \( -name '*.rs' -o -name '*.toml' -o -name '*.pest' -o -name '*.xml' -o -name '*.py' -o -name '*.pyi' -o -name '*.rules' \) -print 2>/dev/null)

.PHONY: help setup apt demo test test-rust test-python lint format bench clean

help:
	@echo "make demo   set up, then run piste's main job"
	@echo "make test   set up, then run every check and test (lint, Rust, then Python)"
	@echo "make lint   formatting, clippy, ruff and mypy (no test runs)"
	@echo "make format rustfmt, ruff's import order and ruff format, applied to the tree"
	@echo "make bench  benchmarks, each a table of ratios measured side by side"
	@echo "make setup  install everything piste needs (idempotent)"

setup: apt $(PIP_STAMP) $(MUJOCO_LINK) $(NATIVE_STAMP)

apt:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(PIP_STAMP): requirements.txt
	@test -x $(PY) || python3 -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r requirements.txt
	@touch $@

# The MuJoCo library comes from the pinned PyPI wheel; cargo links it through this folder.
$(MUJOCO_LINK): $(PIP_STAMP)
	@mkdir -p $(MUJOCO_DIR)
	@lib=$$($(PY) -c 'import mujoco, pathlib; print(pathlib.Path(mujoco.__file__).parent / "libmujoco.so.3.17.0")'); \
	test -f "$$lib" || { echo "error: $$lib not found: the mujoco wheel is not the pinned 3.17.0"; exit 1; }; \
	ln -sfn "$$lib" $(MUJOCO_DIR)/libmujoco.so.3.17.0; ln -sfn libmujoco.so.3.17.0 $@

$(NATIVE_STAMP): $(PIP_STAMP) $(MUJOCO_LINK) $(RUST_SOURCES)
	cargo build --release --quiet
	cd bindings && PIP_QUIET=1 VIRTUAL_ENV=$(CURDIR)/$(VENV) PATH=$(CURDIR)/$(VENV)/bin:$$PATH maturin develop --release --quiet
	@touch $@

demo: setup
	$(VENV)/bin/piste run scenarios/quickstart.toml

test: setup lint test-rust test-python

# The checks first: warm, they take under a minute; the tests take many. clippy runs in the dev profile
# that `cargo test` builds next, so most build scripts and proc-macros are compiled once for both (not
# all: the pyo3 crate that clippy also checks adds features to a few shared dependencies); what clippy
# adds is a metadata-only check of the dependencies.
PY_LINT_PATHS := bindings tests bench studies
lint: $(PIP_STAMP) $(MUJOCO_LINK)
	cargo fmt --all --check
	PYO3_PYTHON=$(CURDIR)/$(PY) cargo clippy --quiet --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff format --check --quiet $(PY_LINT_PATHS)
	$(VENV)/bin/ruff check --quiet $(PY_LINT_PATHS)
	$(VENV)/bin/mypy

# What `make lint` checks for layout, applied: run it before committing.
format: $(PIP_STAMP)
	cargo fmt --all
	$(VENV)/bin/ruff check --quiet --select I --fix $(PY_LINT_PATHS)
	$(VENV)/bin/ruff format --quiet $(PY_LINT_PATHS)

test-rust:
	cargo test --quiet

test-python:
	$(VENV)/bin/pytest -q

bench: setup
	cargo bench --quiet -p piste-sim --bench engine
	$(VENV)/bin/pip install -q --disable-pip-version-check --no-deps -r bench/requirements-nodeps.txt
	cargo bench --quiet -p piste-sim --bench scaling
	cargo bench --quiet -p piste-sim --bench actor
	$(VENV)/bin/python -m bench

clean:
	cargo clean
	rm -rf $(VENV) .mujoco
