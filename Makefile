# Two set-up commands do everything on a fresh machine with Python 3.11+:
#   make serve   (the runtime only, then the API + 2 workers; `make demo` processes a shipped trial)
#   make test    (the runtime and the test tools, then the whole suite)
# pip prints its progress; the first install takes ~2-5 min (numpy, scipy, numba, CasADi, ezc3d
# wheels), then the dynamics engine is compiled once (~20-60 s, cached in .venv's package folder).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip install --progress-bar on
RUNTIME_STAMP := $(VENV)/.runtime-stamp
TEST_STAMP    := $(VENV)/.test-stamp
BENCH_STAMP   := $(VENV)/.bench-stamp

.PHONY: install install-test test demo serve bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) --upgrade pip

$(RUNTIME_STAMP): pyproject.toml | $(PY)
	@echo "gaitlab: installing the runtime from pyproject.toml (first time: a few minutes)"
	$(PIP) -e '.[fast]'
	@echo "gaitlab: compiling the dynamics engine once, so the first fit does not wait for it"
	$(VENV)/bin/gaitlab warm-up
	touch $@

$(TEST_STAMP): $(RUNTIME_STAMP)
	@echo "gaitlab: installing the test tools (pytest, Playwright, schemathesis, ...)"
	$(PIP) -e '.[test]'
	touch $@

$(BENCH_STAMP): $(TEST_STAMP)
	$(PIP) -e '.[test,bench]'
	touch $@

install: $(RUNTIME_STAMP)

install-test: $(TEST_STAMP)

test: $(TEST_STAMP)
	$(PY) -m pytest -q

demo: $(RUNTIME_STAMP)
	$(VENV)/bin/gaitlab demo

serve: $(RUNTIME_STAMP)
	$(VENV)/bin/gaitlab serve --workers 2

bench: $(BENCH_STAMP)
	$(VENV)/bin/gaitlab bench process
	$(VENV)/bin/gaitlab bench dynamics
	$(VENV)/bin/gaitlab bench fit
	$(VENV)/bin/gaitlab bench api

clean:
	rm -rf $(VENV) .pytest_cache
