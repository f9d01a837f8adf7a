# Two entry points (see README):
#   make run   create .venv if needed, install, run `pvs-verify` on the paper's defaults
#   make test  create .venv if needed, install, run the whole test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test install clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $@

# pvs-verify exits 1 when some claim of the paper fails and 3 when some check stayed
# inconclusive or could not run: both are results the table explains, so `make run` succeeds on
# 0, 1 and 3 and fails on 2 (bad input) or anything else (a crash).
run: $(STAMP)
	@$(BIN)/pvs-verify; rc=$$?; echo "pvs-verify exit code $$rc (0: all claims hold, 1: some claim fails, 2: bad input, 3: some check inconclusive or not run, 4: internal error)" >&2; test $$rc -eq 0 -o $$rc -eq 1 -o $$rc -eq 3

# pytest's exit code 5 ("no tests collected") counts as a failure.
test: $(STAMP)
	@$(BIN)/python -m pytest; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
