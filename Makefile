# Two commands on a fresh machine:  `make run`  and  `make test`.
# Both install from uv.lock (exact versions and hashes), so two machines get the same environment.
PY      ?= python3
UV_VER  := 0.13.15
TOOLS   := .tools
UV      := $(TOOLS)/bin/uv
VENV    := .venv
BIN     := $(VENV)/bin
LATEST  := .venv-latest
SUDO    := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
export UV_PYTHON_DOWNLOADS := never
export UV_PROJECT_ENVIRONMENT := $(VENV)

.PHONY: setup setup-test system-deps run test test-latest lock lint bench clean

# Offscreen rendering (mfrl scene show, run plots of MuJoCo views) needs OSMesa from Debian.
system-deps:
	@if ! ldconfig -p 2>/dev/null | grep -q libOSMesa; then \
	  echo "installing libosmesa6 (offscreen OpenGL for MuJoCo)"; \
	  ($(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq libosmesa6 >/dev/null) \
	    || echo "warning: could not install libosmesa6; offscreen rendering will be unavailable"; \
	fi

# uv itself, pinned, in a folder of its own (uv sync manages .venv exactly).
$(UV):
	$(PY) -m venv $(TOOLS)
	$(TOOLS)/bin/pip install --quiet uv==$(UV_VER)

setup: system-deps $(UV)
	$(UV) sync --frozen --inexact --python $(PY) --quiet

setup-test: system-deps $(UV)
	$(UV) sync --frozen --extra test --extra ray --python $(PY) --quiet

run: setup
	$(BIN)/mfrl run

test: setup-test
	$(BIN)/ruff check mfrl tests benchmarks
	$(BIN)/pytest

# Refresh uv.lock to the newest releases that pyproject.toml allows (then run `make test`).
lock: $(UV)
	$(UV) lock --upgrade --python $(PY)

# The suite against the newest releases, ignoring the lock: finds an upstream break on purpose.
test-latest: system-deps $(UV)
	$(UV) venv $(LATEST) --python $(PY) --quiet --allow-existing
	$(UV) pip install --python $(LATEST)/bin/python --upgrade --quiet -e '.[test,ray]'
	$(UV) pip list --python $(LATEST)/bin/python --format freeze \
	  | grep -iE '^(mujoco|numpy|scipy|pymavlink|gymnasium|matplotlib|ray)=='
	$(LATEST)/bin/ruff check mfrl tests benchmarks
	$(LATEST)/bin/pytest

bench: setup-test
	$(BIN)/python benchmarks/gp_speed.py
	$(BIN)/python benchmarks/step_speed.py --no-baseline
	$(BIN)/python benchmarks/vi_speed.py
	$(BIN)/python benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) $(LATEST) $(TOOLS) runs
