# The two commands a new user runs: `make demo` and `make test` (the fast suite).
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install test test-portable test-all demo bench lint clean

# Idempotent: re-installs only when pyproject.toml changed since the last install.
# Extras: fast = numba kernels, io = Parquet, interop = python-control export,
# ros / px4 / hdf5 = log readers (ROS 1/2 bags, PX4 ULog, HDF5), parallel = dask,
# platform = the browser platform server.
install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev,fast,io,interop,ros,px4,mavlink,hdf5,parallel,platform,benchmarks]"
	@touch $(STAMP)

# The fast suite: every test except those marked slow (long Monte Carlo and long-run
# studies), which `make test-all` adds.  Both include the import-layer contracts
# (tests/test_layers.py, import-linter).
# The browser end-to-end tests run in a process of their own: their wall-clock waits on the
# platform's simulation timed out at the end of a single 2 000-test process (twice) but
# never in a fresh one.
# The fast suite runs on TEST_WORKERS processes (pytest-xdist; a test file stays on one
# worker, so its module fixtures are built once): two, the cores CI has.
BROWSER_TESTS := tests/test_platform_browser.py
TEST_WORKERS ?= 2
test: install
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "not slow" --ignore=$(BROWSER_TESTS)
	$(PY) -m pytest -q -m "not slow" $(BROWSER_TESTS)

# The numerically sensitive tests again under two OpenBLAS kernels other than the one the
# machine picks (results must not depend on the BLAS kernel: AMD EPYC machines run Haswell's,
# many Intel ones SkylakeX's); .ci/run runs it after `make test`.
PORTABLE_TESTS := tests/test_identify_hammerstein.py::test_seed_literal_construction_picks_a_wrong_order_when_it_is_chosen \
                  tests/test_platform.py::test_identifier_reports_a_learnable_model \
                  tests/test_auv_layout.py::test_remus_fingerprints_unchanged \
                  tests/test_vehicle_identification.py
test-portable: install
	OPENBLAS_CORETYPE=Haswell $(PY) -m pytest -q -m "not slow" $(PORTABLE_TESTS)
	OPENBLAS_CORETYPE=Sandybridge $(PY) -m pytest -q -m "not slow" $(PORTABLE_TESTS)

# Every test, the slow ones included (tens of minutes on two cores).
test-all: install
	$(PY) -m pytest -q

# The main job: the seed paper's three experiments on the built-in simulator, quick
# version (same protocols, shorter records), with metrics.json and a self-contained report.
demo: install
	$(VENV)/bin/auvsid reproduce --quick --out runs/demo --force
	@echo "open runs/demo/report.html in a browser"

bench: install
	@for f in bench/*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

lint: install
	$(VENV)/bin/ruff check src tests bench

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
