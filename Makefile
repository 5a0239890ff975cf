# Two commands on a fresh machine: `make demo` and `make test`. Each creates or reuses .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell cksum pyproject.toml | cut -d' ' -f1)

.PHONY: demo test test-fast bench bench-gpu install clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(PY) -m roomseg_jax.cli demo

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

bench: $(STAMP)
	$(PY) -m roomseg_jax.benchmarks.table

# batch-runner agent-steps/s and episodes/s at B = 64, 256, 1024 on the device jax sees (a GPU after
# `$(PY) -m pip install -e '.[cuda]'`); BENCH_GPU_ARGS=--quick: B = 4, 8, a check that runs on a CPU
bench-gpu: $(STAMP)
	$(PY) -m roomseg_jax.benchmarks.gpu $(BENCH_GPU_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info
