# Entry points (see README):
#   make run     create .venv if needed, install, run `pvs-verify` on the paper's defaults
#   make test    create .venv if needed, install, run the whole test suite
#   make test-quick   the suite without the tests marked slow (CI runs it on other Pythons)
#   make lab     install JupyterLab into .venv (the `lab` extra) and open the notebooks
#   make test-lowest  the declared lower bounds of the dependencies, tested (CI runs it)
#   make typecheck    mypy on pvs_verify and derivations (the `types` extra; CI runs it)
#   make docs         the docs site into build/docs (offline, warnings are errors; CI runs it)
#   make docs-serve   make docs, then serve build/docs at http://localhost:8000 (PORT=...)
#   make wheel-test   build the wheel and sdist, check them, run the default run from the wheel
# PYTHON chooses the interpreter (default python3); a .venv made by another Python version is
# rebuilt, with a note.
PYTHON ?= python3
# Python's bytecode and pytest's rewritten test modules are kept in __pycache__ (git ignores
# it) even where the environment asks Python not to write them: each test process and each
# command a test starts would otherwise compile every module again.
unexport PYTHONDONTWRITEBYTECODE
VENV   ?= .venv
BIN    := $(VENV)/bin
PYVER  := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
# Two stamps: the tool alone (make run, statuses) and the tool with its test tools (make test);
# the second implies the first. A change to pyproject.toml makes both stale.
STAMP  := $(VENV)/.installed-$(PYVER)
TOOLS  := $(VENV)/.installed-$(PYVER)-test
# The suite runs on every processor (pytest-xdist); tests that share one expensive fixture stay
# on one worker (--dist loadgroup, tests/conftest.py); the 20 slowest tests are listed at the end.
PARALLEL := -n auto --dist loadgroup --durations=20
PYTEST := $(BIN)/python -m pytest $(PARALLEL)

.PHONY: run test test-quick statuses install clean lab test-lowest test-lowest-runtime \
        test-lowest-reference typecheck docs docs-serve wheel-test

install: $(STAMP)

# $(venv) makes $(VENV) with $(PYTHON) where it is missing or of another Python version.
define venv
@test -n "$(PYVER)" || { echo "make: '$(PYTHON)' is not a working Python; set PYTHON=/path/to/python3.11 (or newer)" >&2; exit 1; }
@if [ -x $(BIN)/python ] && [ "$$($(BIN)/python -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" != "$(PYVER)" ]; then \
  echo "make: $(VENV) was made by another Python version; rebuilding it with $(PYTHON) ($(PYVER))" >&2; rm -rf $(VENV); fi
@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || { echo "make: '$(PYTHON) -m venv' failed: install python3-venv (Debian/Ubuntu: apt-get install python3-venv)" >&2; exit 1; }
$(BIN)/python -m pip install --quiet --upgrade pip
endef

$(STAMP): pyproject.toml
	$(venv)
	$(BIN)/python -m pip install --quiet -e .
	@rm -f $(VENV)/.installed-*
	@touch $@

$(TOOLS): pyproject.toml
	$(venv)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@rm -f $(VENV)/.installed-*
	@touch $(STAMP) $@

# pvs-verify exits 1 when some claim of the paper fails and 3 when some check stayed
# inconclusive or could not run: both are results the table explains, so `make run` succeeds on
# 0, 1 and 3 and fails on 2 (bad input), 4 (internal error) or anything else.
run: $(STAMP)
	@$(BIN)/pvs-verify; rc=$$?; echo "pvs-verify exit code $$rc (0: all claims hold, 1: some claim fails, 2: bad input, 3: some check inconclusive or not run, 4: internal error)" >&2; test $$rc -eq 0 -o $$rc -eq 1 -o $$rc -eq 3

# pytest's exit code 5 ("no tests collected") counts as a failure.
test: $(TOOLS)
	@$(PYTEST); rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc

test-quick: $(TOOLS)
	@$(PYTEST) -q -m "not slow"; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc

# mypy (the `types` extra, installed once into $(VENV) beside the test tools) on both packages,
# as pyproject.toml's [tool.mypy] says, for the version of $(PYTHON): numpy's stubs for Python
# 3.12 and later are written in 3.12 syntax, which mypy reads only for such a version. Any
# error fails.
TYPES_STAMP := $(VENV)/.installed-$(PYVER)-types
$(TYPES_STAMP): $(TOOLS)
	$(BIN)/python -m pip install --quiet -e '.[test,types]'
	@touch $@

typecheck: $(TYPES_STAMP)
	$(BIN)/python -m mypy --python-version $(PYVER)

# The docs site (docs/, the `docs` extra installed once into .venv beside the test tools), built
# offline into build/docs with every warning an error (-W --keep-going -n: nitpicky, so a link
# or reference without a target fails too). The notebooks are not executed by the build where
# tests/test_notebooks.py has kept a current execution of them in build/notebooks
# (docs/_ext/notebook_store.py); MathJax is Debian's libjs-mathjax, copied into the site.
DOCS_STAMP := $(VENV)/.installed-$(PYVER)-docs
DOCS_OUT   := build/docs
$(DOCS_STAMP): $(TOOLS)
	$(BIN)/python -m pip install --quiet -e '.[test,docs]'
	@touch $@

docs: $(DOCS_STAMP)
	@test -f /usr/share/javascript/mathjax/MathJax.js || { [ "$$(id -u)" = 0 ] && apt-get install -y --no-install-recommends libjs-mathjax >/dev/null; } || { echo "make: the docs need Debian's libjs-mathjax (apt-get install libjs-mathjax)" >&2; exit 1; }
	$(BIN)/python -m sphinx -W --keep-going -n -q -b html docs $(DOCS_OUT)
	@echo "docs: $(DOCS_OUT)/index.html (make docs-serve serves it)"

docs-serve: docs
	$(BIN)/python -m http.server --directory $(DOCS_OUT) $(or $(PORT),8000)

# The wheel and the sdist (python -m build, in a fresh build environment), their metadata
# checked (twine check --strict), the wheel installed into a fresh venv (not editable) and the
# default run there: its verdict statuses must equal the editable install's (make statuses).
WHEEL_VENV := .venv-wheel
wheel-test: statuses
	@rm -rf dist $(WHEEL_VENV)
	$(BIN)/python -m pip install --quiet -e '.[package]'
	$(BIN)/python -m build --outdir dist . >/dev/null
	$(BIN)/python -m twine check --strict dist/*
	$(PYTHON) -m venv $(WHEEL_VENV)
	$(WHEEL_VENV)/bin/python -m pip install --quiet dist/*.whl
	@cd /tmp && $(abspath $(WHEEL_VENV))/bin/pvs-verify --format json > $(abspath $(WHEEL_VENV))/default-run.json; rc=$$?; test $$rc -eq 0 -o $$rc -eq 1 -o $$rc -eq 3
	$(BIN)/python .ci/same_statuses.py $(VENV)/default-run.json $(WHEEL_VENV)/default-run.json

# The default run's verdict statuses as JSON lines (CI compares them across Pythons).
statuses: $(STAMP)
	@$(BIN)/pvs-verify --format json > $(VENV)/default-run.json; rc=$$?; test $$rc -eq 0 -o $$rc -eq 1 -o $$rc -eq 3

# JupyterLab on the notebooks (installed once into .venv from the `lab` extra).
lab: $(STAMP)
	@$(BIN)/python -c 'import jupyterlab' 2>/dev/null || $(BIN)/python -m pip install --quiet -e '.[lab]'
	$(BIN)/jupyter lab notebooks/

# The lower bounds that pyproject.toml declares, installed and tested (.ci/lower_bounds.py pins
# them): the project's dependencies and test tools at their lowest in one fresh venv (the suite
# but the docs test, which makes its own venvs at the newest versions, and the default run
# whose statuses CI compares with .venv's), the tests' independent
# references (python-control, slycot, cvxopt) at theirs in another (slycot's lowest wheel needs
# numpy 2, above numpy's own lower bound). Old releases print deprecation warnings of their
# own: not shown.
LOWEST := .venv-lowest
test-lowest: test-lowest-runtime test-lowest-reference

test-lowest-runtime:
	@rm -rf $(LOWEST)
	$(PYTHON) -m venv $(LOWEST)
	$(PYTHON) .ci/lower_bounds.py runtime $(LOWEST)
	$(LOWEST)/bin/python -m pip install --quiet --upgrade pip
	$(LOWEST)/bin/python -m pip install --quiet -c $(LOWEST)/constraints.txt -r $(LOWEST)/requirements.txt -e .
	@$(LOWEST)/bin/python -m pytest $(PARALLEL) -q -p no:warnings --ignore=tests/test_docs.py; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc
	@$(LOWEST)/bin/pvs-verify --format json > $(LOWEST)/default-run.json; rc=$$?; test $$rc -eq 0 -o $$rc -eq 1 -o $$rc -eq 3

test-lowest-reference:
	@rm -rf $(LOWEST)-reference
	$(PYTHON) -m venv $(LOWEST)-reference
	$(PYTHON) .ci/lower_bounds.py reference $(LOWEST)-reference
	$(LOWEST)-reference/bin/python -m pip install --quiet --upgrade pip
	$(LOWEST)-reference/bin/python -m pip install --quiet -c $(LOWEST)-reference/constraints.txt -e '.[test]'
	@$(LOWEST)-reference/bin/python -m pytest -q -p no:warnings -m reference; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc

clean:
	rm -rf $(VENV) .venv-* build dist docs/generated *.egg-info .pytest_cache
