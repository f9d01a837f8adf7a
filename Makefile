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

# pvs-verify exits 1 when the tool ran and some claim of the paper fails: that is a result,
# not a breakdown, so `make run` succeeds on 0 and 1 and fails on 2 (bad input) and 3 (error).
run: $(STAMP)
	@$(BIN)/pvs-verify; rc=$$?; echo "pvs-verify exit code $$rc (0: all claims hold, 1: some claim fails, 2: bad input, 3: error/inconclusive)" >&2; test $$rc -le 1

# pytest's exit code 5 ("no tests collected") counts as a failure.
test: $(STAMP)
	@$(BIN)/python -m pytest; rc=$$?; if [ $$rc -eq 5 ]; then echo "no tests collected" >&2; exit 1; fi; exit $$rc

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
