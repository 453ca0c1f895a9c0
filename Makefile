# Two set-up commands do everything on a fresh machine with Python 3.11+:
#   make serve   (the API + 2 workers; `make demo` processes a shipped trial)
#   make test
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
BENCH_STAMP := $(VENV)/.bench-stamp

.PHONY: install test demo serve bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(VENV)/bin/gaitlab demo

serve: $(STAMP)
	$(VENV)/bin/gaitlab serve --workers 2

bench: $(BENCH_STAMP)
	$(VENV)/bin/gaitlab bench process
	$(VENV)/bin/gaitlab bench dynamics
	$(VENV)/bin/gaitlab bench fit
	$(VENV)/bin/gaitlab bench api

clean:
	rm -rf $(VENV) .pytest_cache
