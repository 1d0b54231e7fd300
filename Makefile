# Two commands do all the set-up on a fresh Debian machine with Python 3.11:
#   make sim    a simulated session (creates .venv and installs the project on first use)
#   make test   the whole test suite (also installs the Debian packages the tests need)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
DURATION ?= 30
ARGS ?=

.PHONY: sim test bench lint system-deps plots screenshot web-lag native-lag pilot-screenshot experiment schemas clean

$(STAMP): pyproject.toml lab/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]" -e ./lab
	$(BIN)/rerun analytics disable >/dev/null 2>&1 || true
	touch $(STAMP)

sim: $(STAMP)
	$(BIN)/blimp sim --duration $(DURATION) $(ARGS)

system-deps:
	bash deploy/setup/system-deps.sh

test: $(STAMP) system-deps
	$(BIN)/python -m pytest $(ARGS)

bench: $(STAMP)
	$(BIN)/blimp bench

lint: $(STAMP)
	$(BIN)/ruff check schemas services dashboards lab tests

plots: $(STAMP)
	$(BIN)/blimp sim-plots docs/img

screenshot: $(STAMP) system-deps
	$(BIN)/blimp sim --lockstep --duration 18 --pilot synthetic:1 --save runs/readme.rrd
	$(BIN)/blimp dashboard screenshot runs/readme.rrd docs/img/dashboard.png

# The keyboard pilot's terminal UI, as the README shows it (rich renders SVG; Chromium the PNG).
pilot-screenshot: $(STAMP) system-deps
	$(BIN)/python -m lab.keyboard_picture --svg docs/img/keyboard.svg --png docs/img/keyboard.png

# The browser lag measurement (Playwright + Chromium on `blimp sim --web`) and its README figure.
web-lag: $(STAMP) system-deps
	BLIMP_LAG_TEST=1 BLIMP_LAG_BUDGET_S=1 LAG_FIGURE=docs/img/web_lag.png \
		$(BIN)/python -m pytest -q -s tests/dashboards/test_web_lag.py -p no:randomly

# The same for the native viewer (headless `rerun` on `blimp sim --rerun-connect`).
native-lag: $(STAMP) system-deps
	BLIMP_LAG_TEST=1 BLIMP_LAG_BUDGET_S=1 LAG_FIGURE=docs/img/native_lag.png \
		$(BIN)/python -m pytest -q -s tests/dashboards/test_native_lag.py -p no:randomly

experiment: $(STAMP)  # the published results (README, "The ring-crossing experiment"); ~30 min on 2 cores
	$(BIN)/blimp experiment crossing --out docs/results/crossing --seeds 10 --manoeuvre-seeds 10 --jobs 2
	$(BIN)/blimp experiment tradeoff --out docs/results/tradeoff --seeds 10 --pilots analog --jobs 2 \
		--reuse docs/results/crossing/metrics.json
	$(BIN)/blimp experiment tradeoff --out docs/results/tradeoff-discrete --seeds 10 --pilots discrete \
		--points manual,assist,assist-literal,assist_turn,assist_turn-preempt,assist_turn-rate0.5,assist_turn-literal,continuous \
		--jobs 2 --reuse docs/results/crossing/metrics.json

schemas: $(STAMP)
	$(BIN)/blimp schemas export build/schemas

clean:
	rm -rf $(VENV) build runs .pytest_cache
