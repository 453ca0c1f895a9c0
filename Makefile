# Two set-up commands do everything on a fresh machine with Python 3.11+:
#   make serve   (until the service lands: make demo)
#   make test
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: install test demo serve bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(VENV)/bin/gaitlab demo

serve: $(STAMP)
	$(VENV)/bin/gaitlab serve --workers 2

bench: $(STAMP)
	$(VENV)/bin/gaitlab bench process
	$(VENV)/bin/gaitlab bench dynamics

clean:
	rm -rf $(VENV) .pytest_cache
