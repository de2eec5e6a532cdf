# filvtk: two commands on a fresh machine.
#   make demo   set up .venv and run the main job (the clover rod and its movie) into out/clover
#   make test   set up .venv (+ Debian packages for the integration tests) and run the tests
#   make docs   build the documentation site into site/ (warnings are errors)
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
PIP     = $(PY) -m pip -q --disable-pip-version-check

.PHONY: demo test docs venv deps-demo deps-test system-deps lint bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -U pip

# compileall: the .pyc files a (non-editable) pip install writes, here too where
# PYTHONDONTWRITEBYTECODE is set (else every run compiles filvtk's modules again: 0.09 s)
$(VENV)/.demo-installed: pyproject.toml | $(PY)
	$(PIP) install -e ".[fft,jit]"
	$(PY) -m compileall -q filvtk
	touch $@

$(VENV)/.test-installed: pyproject.toml | $(PY)
	$(PIP) install -e ".[all]"
	$(PY) -m compileall -q filvtk
	touch $@ $(VENV)/.demo-installed

deps-demo: $(VENV)/.demo-installed
deps-test: $(VENV)/.test-installed

system-deps:
	bash scripts/system-deps.sh

demo: deps-demo
	bash scripts/system-deps.sh render
	$(VENV)/bin/filvtk run examples/clover.toml --out out/clover --overwrite
	$(VENV)/bin/filvtk render out/clover --movie out/clover/clover.mp4 --field twist

test: deps-test system-deps
	$(PY) -m pytest

docs: deps-test
	$(PY) -m mkdocs build --strict --site-dir site

lint: deps-test
	$(VENV)/bin/ruff check filvtk plugins tests benchmarks

clean:
	rm -rf out site .pytest_cache
