# One-command set-up on a fresh machine: `make demo` runs the main job, `make test` the suite.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast bench lint venv browser clean

$(STAMP): pyproject.toml setup.py bioloid-gymnasium.pth
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

# headless Chromium for the browser test of the HTML viewer (Debian's package)
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; fi; }

# The main job: the gymnast's handstand on the high bar, with every non-ideality of the
# thesis's chapter 6, rendered to a video and an interactive 3D page.
demo: $(STAMP)
	MUJOCO_GL=egl $(BIN)/bioloid simulate handstand --scenario compensated-all --duration 10 \
	  --plot handstand.png --video handstand.mp4 --html handstand.html

# Two passes: the tests that compute run on 2 processes (pytest-xdist, a test file per
# process); those marked `serial` (the pty/socket bus, real-time loops, the benchmarks) then
# run alone, so that no other test competes with their clocks. Each pass lists its 15
# slowest tests, so that a CI log says where the suite's time goes.
PYTEST := MUJOCO_GL=egl $(BIN)/python -m pytest -q
test: $(STAMP) browser
	mkdir -p .benchmarks
	$(PYTEST) tests -m "not serial" -n 2 --dist loadfile --durations=15
	$(PYTEST) tests benchmarks -m serial --benchmark-json=.benchmarks/latest.json --durations=15

# the fast set for development: no slow, no browser tests, no benchmarks
test-fast: $(STAMP)
	$(PYTEST) tests -m "not slow and not browser and not serial" -n 2 --dist loadfile
	$(PYTEST) tests -m "not slow and not browser and serial"

# every benchmark (each against its baseline in the same process), then one table of them
# (printed even when a benchmark failed; the exit status is pytest's)
bench: $(STAMP)
	mkdir -p .benchmarks
	$(PYTEST) benchmarks --benchmark-json=.benchmarks/bench.json; s=$$?; \
	  $(BIN)/python -m benchmarks.table .benchmarks/bench.json; exit $$s

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks
