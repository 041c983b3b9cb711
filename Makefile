# Two commands do everything on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup build-c demo test test-slow lint bench clean

setup: $(STAMP)

# torch is pinned and installed first, on its own, so that no dependency can pull a CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	$(MAKE) --no-print-directory -s build-c
	touch $(STAMP)

# Compile the committed CasADi-generated C and the sim's C kernel into shared libraries
# (no-ops when up to date; with no compiler the pure-Python paths run instead).
build-c:
	-$(BIN)/python -m controllers.build
	-$(BIN)/python -m sim.fast.build

demo: $(STAMP) build-c
	$(BIN)/huauv demo

test: $(STAMP) build-c
	$(BIN)/python -m pytest

# Long runs outside `make test`: each algorithm learning a tiny reach task (about a CPU minute each).
test-slow: $(STAMP) build-c
	$(BIN)/python -m pytest -m slow

lint: $(STAMP)
	$(BIN)/ruff check .

bench: $(STAMP) build-c
	$(BIN)/huauv bench sim --json
	$(BIN)/huauv bench controller --json
	$(BIN)/huauv bench ekf --json
	$(BIN)/huauv bench sitl --json
	$(BIN)/huauv bench policy --json
	$(BIN)/huauv bench train --json

clean:
	rm -rf $(VENV) build *.egg-info
