# Two commands on a fresh machine:  `make demo`  and  `make test`.
# Each creates the venv (.venv) and installs the project when missing.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
BUILD_DEPS := $(VENV)/.fc-esc-build-deps
STAMP := $(VENV)/.fc-esc-installed
# Everything here runs the installed package, never the checkout: no process
# puts its cwd or script directory on sys.path (as with python -P).
export PYTHONSAFEPATH := 1
# The install is not editable: reinstall when anything it installs changes,
# i.e. the packages of pyproject's wheel.packages (files and directories, so
# that a removed file counts), their maps, and the interfaces.
PACKAGES := $(shell $(PYTHON) -c 'import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["tool"]["scikit-build"]["wheel"]["packages"])')
$(if $(PACKAGES),,$(error cannot read tool.scikit-build.wheel.packages from pyproject.toml))
INSTALL_INPUTS := pyproject.toml cmake/CMakeLists.txt resource/node_launcher.in $(shell find ros -type f) \
  $(shell find $(PACKAGES) msgs_schema -name __pycache__ -prune -o -print)

.PHONY: demo test lint bench install clean

# The build requirements are installed in the venv and pip builds without
# isolation in a build tree kept in the venv, so a reinstall rebuilds only
# what changed (the interfaces' typesupport only when they change).
$(BUILD_DEPS): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -c 'import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"], sep="\n")' \
	  > $(VENV)/build-requirements.txt
	$(PY) -m pip install -q -r $(VENV)/build-requirements.txt
	touch $@

$(STAMP): $(BUILD_DEPS) $(INSTALL_INPUTS)
	$(PY) -m pip install -q --no-build-isolation -C build-dir=$(VENV)/build ".[test,lint]"
	touch $@

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m fc_harness.run --out runs/demo --force $(DEMO_ARGS)

test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

# ruff over the whole tree, mypy over the pure cores (pyproject.toml says which).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(PY) bench/bench_planner.py
	$(PY) bench/bench_planner.py --ros
	$(PY) bench/bench_sim.py
	$(PY) bench/bench_graph.py
	$(PY) bench/bench_esc_dither.py
	$(PY) bench/bench_param_client.py
	$(PY) bench/bench_foxglove.py
	$(PY) bench/bench_runner.py --subset 12 --hours 1

clean:
	rm -rf $(VENV) .venv-pure runs
