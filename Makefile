# Quick start: `make demo` and `make test`. Each sets itself up in .venv on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test test-all demo bench clean

$(STAMP): pyproject.toml setup.py jamanalysis/_native.c
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[all]'
	@touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

test-all: $(STAMP)
	$(PY) -m pytest -m ''

demo: $(STAMP)
	$(VENV)/bin/jamanalyze demo --out demo-report

bench: $(STAMP)
	$(PY) bench/bench_analyze.py

clean:
	rm -rf $(VENV) demo-report .pytest_cache
