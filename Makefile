# Two entry points, each doing its own set-up in .venv with the pinned versions:
#   make reproduce     the paper's reproduction at its default settings (ARGS=... passes options)
#   make test          the whole test suite (what CI runs)
# Also:
#   make test-latest   the suite on the newest versions pyproject.toml allows (in .venv-latest)
#   make lock          rerun test-latest and, if it passes, write those versions to constraints.txt
#   make docs          the documentation site, in build/site (strict: any warning fails the build)
#   make test-marl     tests/marl with the [marl] extra (BenchMARL, CPU torch) in .venv-marl
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
EXTRAS := .[test,envs,ray,dev,docs]
LATEST := .venv-latest
MARL_VENV := .venv-marl
MARL_STAMP := $(MARL_VENV)/.installed

.PHONY: reproduce test test-latest test-marl setup-marl lock setup lint bench docs clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -c constraints.txt pip
	PIP_CONSTRAINT=constraints.txt $(BIN)/pip install --quiet -c constraints.txt -e '$(EXTRAS)'
	touch $(STAMP)

setup: $(STAMP)

# The [marl] extra lives in its own venv, so that `make setup` stays light (no torch).
$(MARL_STAMP): pyproject.toml constraints.txt constraints-marl.txt
	$(PYTHON) -m venv $(MARL_VENV)
	$(MARL_VENV)/bin/pip install --quiet -c constraints.txt pip
	PIP_CONSTRAINT="constraints.txt constraints-marl.txt" $(MARL_VENV)/bin/pip install --quiet \
	  -c constraints.txt -c constraints-marl.txt -e '.[test,envs,dev,marl]'
	touch $(MARL_STAMP)

setup-marl: $(MARL_STAMP)

test-marl: $(MARL_STAMP)
	OMP_NUM_THREADS=1 $(MARL_VENV)/bin/python -m pytest -q tests/marl

reproduce: $(STAMP)
	$(BIN)/decpomdp reproduce $(ARGS)

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

test-latest:
	rm -rf $(LATEST)
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet --upgrade pip setuptools wheel
	$(LATEST)/bin/pip install --quiet --upgrade -e '$(EXTRAS)'
	$(LATEST)/bin/pip freeze --exclude-editable > $(LATEST)/versions.txt
	$(LATEST)/bin/python -m pytest -n 2 -q

lock: test-latest
	{ echo "# Exact versions the test suite passed with; make lock regenerates this file."; \
	  echo "# setuptools and wheel are the build's (PIP_CONSTRAINT pins the build environment)."; \
	  $(LATEST)/bin/pip freeze --all --exclude-editable; } > constraints.txt.tmp
	mv constraints.txt.tmp constraints.txt

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

# NO_MKDOCS_2_WARNING: silences mkdocs-material's end-of-life banner, which is not a build
# warning (strict mode does not count it) but reads like one in CI's log.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

clean:
	rm -rf $(VENV) $(LATEST) $(MARL_VENV) build dist src/*.egg-info
