PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test test-slow demo bench clean

$(BIN)/python:
	@command -v $(PY) >/dev/null 2>&1 || { echo "error: $(PY) not found (set PY=...)" >&2; exit 2; }
	@$(PY) -m venv $(VENV) >&2

# Re-install only when the project metadata changes: `make install` is idempotent.
$(STAMP): pyproject.toml | $(BIN)/python
	@echo "installing fleetwear into $(VENV)" >&2
	@$(BIN)/python -m pip install -q --upgrade pip >&2
	@$(BIN)/python -m pip install -q -e '.[test]' >&2
	@touch $(STAMP)

install: $(STAMP)

# Two pytest-xdist workers, a group of tests each at a time: a test module, or the modules that
# read the same trajectory tables (their module fixtures run once); the longest groups first.
# The workers share one trajectory-table cache (tests/conftest.py); --no-loadscope-reorder keeps
# that order (pytest-xdist >= 3.8). TEST_WORKERS=0 runs in one process.
TEST_WORKERS ?= 2

test: install
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder)

test-slow: install
	$(BIN)/python -m pytest -q -m slow

demo: install
	$(BIN)/fleetwear demo --out reports/demo

bench: install
	@$(BIN)/fleetwear bench

clean:
	rm -rf $(VENV) build *.egg-info
