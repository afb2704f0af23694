# The two commands a new user runs: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install test demo bench lint clean

# Idempotent: re-installs only when pyproject.toml changed since the last install.
# Extras: fast = numba kernels, io = Parquet, interop = python-control export.
install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev,fast,io,interop]"
	@touch $(STAMP)

test: install
	$(PY) -m pytest -q -m "not slow"

# For now the main job is a simulation of the paper's Case 1 inputs (seed §4.2) with EIV
# noise; the reproduction of the three experiments replaces it.
demo: install
	$(VENV)/bin/auvsid simulate --vehicle remus100-fossen --signal sines --duration 600 \
		--noise 30dB --seed 0 --out runs/demo --force
	@echo "demo outputs: runs/demo/log.csv and runs/demo/simulation.png" 

bench: install
	@for f in bench/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

lint: install
	$(VENV)/bin/ruff check src tests bench

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
