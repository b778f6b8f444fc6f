PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test lint clean fuzz

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: setup
	$(BIN)/lab serve

# Two workers: CI's cores (tests/conftest.py groups the tests so that this is safe).
WORKERS ?= 2

test: setup
	$(BIN)/python -m pytest -q -n $(WORKERS) --dist loadgroup $(PYTEST_ARGS)

lint: setup
	$(BIN)/ruff check .

# The fuzz suite at length: thousands of mutated files and checkpoints in bounded child
# processes, and the Hypothesis parsers (CI runs a few hundred of each with `make test`).
fuzz: setup
	LAB_FUZZ_CASES=$${LAB_FUZZ_CASES:-3000} LAB_FUZZ_EXAMPLES=$${LAB_FUZZ_EXAMPLES:-2000} \
		$(BIN)/python -m pytest -q tests/fuzz tests/scenes/test_hostile_inputs.py $(PYTEST_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info
