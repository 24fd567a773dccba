# drca-gcs: every target installs what it needs into .venv from the package registries.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RUNTIME_STAMP := $(VENV)/.installed-runtime
STAMP := $(VENV)/.installed

.PHONY: demo test test-sitl lint bench clean browser-deps dashboard-figure

# The runtime alone (what `make demo` and the lab need); the test and bench tools on top of it.
$(RUNTIME_STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e .
	$(BIN)/python -m gcs.kernels     # fill the numba cache: no first run compiles (docs/drca.md)
	touch $(RUNTIME_STAMP)

$(STAMP): $(RUNTIME_STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(STAMP)

# The main job on one machine: sitl-mock vehicles + mocap, the daemon over loopback UDP, in real
# time, on the thesis's four-vehicle scenario; then the same mission in lockstep, overlaid.
# Each run logs to its own logs/MISSION_MODE_UTC.mcap; logs/MISSION_MODE.mcap is the newest.
# The web dashboard runs beside the networked flight (its URL is printed; it reads the sim's
# Zenoh telemetry on tcp/127.0.0.1:7447) and is stopped when that flight ends.
DEMO := scenario4_four_vehicle
DASHBOARD_PORT ?= 8080
demo: $(RUNTIME_STAMP)
	@mkdir -p logs
	@$(BIN)/drca-gcs dashboard --port $(DASHBOARD_PORT) >logs/dashboard.out 2>&1 & dash=$$!; \
	trap 'kill $$dash 2>/dev/null; wait $$dash 2>/dev/null' EXIT; \
	for i in $$(seq 100); do grep -q '^dashboard ' logs/dashboard.out && break; \
		kill -0 $$dash 2>/dev/null || break; sleep 0.1; done; \
	url=$$(awk '/^dashboard /{print $$2}' logs/dashboard.out); \
	if [ -z "$$url" ]; then cat logs/dashboard.out; \
		echo "demo: the dashboard did not start (busy? make demo DASHBOARD_PORT=8081)"; exit 1; fi; \
	echo "demo: dashboard at $$url (open it to watch the flight; stopped when it ends)"; \
	$(BIN)/drca-gcs sim missions/$(DEMO).mission
	$(BIN)/drca-gcs sim missions/$(DEMO).mission --lockstep
	$(BIN)/drca-gcs plot logs/$(DEMO)_networked.mcap --overlay logs/$(DEMO)_lockstep.mcap \
		--out out/scenario4_plots

# Debian's headless Chromium for the dashboard's browser test (Playwright drives it; its own
# browser download is never used). Installs only when missing, and only as root.
browser-deps:
	@if [ ! -x /usr/bin/chromium ] && [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	fi

# pytest-xdist: most networked tests sleep in real time, so 4 workers pay off on 2 cores;
# --dist loadgroup keeps a module's shared fixture on one worker (tests/conftest.py).
# Tests marked `alone` run afterwards, one at a time: the two-shard test (four real-time
# processes; beside three other workers on 2 cores its mocap arrives 0.25 s late) and the
# barrier's hover-in-path margin on the realistic PX4 (below d_sep in 2 of 9 runs when three ran
# side by side: the starved simulator answers late; tests/integration/test_daemon.py).
PYTEST_WORKERS ?= 4
test: $(STAMP) browser-deps
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup -m "not sitl and not alone"
	$(BIN)/python -m pytest -q -m "alone and not sitl"

# Real autopilots (docs/autopilots.md): tests/sitl cold-starts ArduCopter SITL instances and flies
# them through `drca-gcs run --config`. Not part of `make test` (pytest deselects marker sitl).
ARDUPILOT_SITL ?= ../shared/tools/ardupilot/arducopter
PX4_SITL ?= ../shared/tools/px4/run.sh
test-sitl: $(STAMP)
	ARDUPILOT_SITL="$(abspath $(ARDUPILOT_SITL))" PX4_SITL="$(abspath $(PX4_SITL))" \
		$(BIN)/python -m pytest -q -m sitl tests/sitl --timeout 900

lint: $(STAMP)
	$(BIN)/ruff check .

# Studies (docs/studies.md): method comparison, thesis section 5.2.5 sensitivity and delay sweeps.
STUDY_OUT := docs/figures
BENCH_MD := BENCHMARKS.md
SCENARIO3 := missions/scenario3_static_obstacle.mission
SWEEP3 = $(BIN)/drca-gcs sweep $(SCENARIO3) --out $(STUDY_OUT) --write $(BENCH_MD) --quiet
BENCH_START := $(shell date +%s)

bench: $(STAMP)
	$(BIN)/python bench/drca_tick.py --write $(BENCH_MD)
	$(BIN)/python bench/maneuver_tick.py --write $(BENCH_MD)
	$(BIN)/python bench/barrier_approach.py --write $(BENCH_MD)
	$(BIN)/python bench/barrier_kernel.py --write $(BENCH_MD)
	$(BIN)/python bench/setpoint_send.py --write $(BENCH_MD)
	$(BIN)/python bench/fuzz.py --write $(BENCH_MD)
	$(BIN)/drca-gcs compare --methods drca,drca_acc,orca,none --out $(STUDY_OUT) \
		--write $(BENCH_MD) --quiet
	$(SWEEP3) --param eps=0.2:1.6:0.2 --csv $(STUDY_OUT)/sweep_eps.csv
	$(SWEEP3) --param dt_rel=0.01,0.02,0.03,0.05,0.07,0.1,0.15,0.2,0.3,0.4,0.5,0.7,1,1.4,2 \
		--csv $(STUDY_OUT)/sweep_dt_rel.csv
	$(SWEEP3) --param gamma=1:10:1 --csv $(STUDY_OUT)/sweep_gamma.csv
	$(SWEEP3) --param d_sep=0.25:2.5:0.25 --csv $(STUDY_OUT)/sweep_d_sep.csv
	$(SWEEP3) --param s_max=0.6:2.0:0.2 --csv $(STUDY_OUT)/sweep_s_max.csv
	$(SWEEP3) --param s_max=1:2:0.2 --param dt=0.08828 --csv $(STUDY_OUT)/sweep_s_max_dt.csv
	$(SWEEP3) --param u_max=2:10:1 --csv $(STUDY_OUT)/sweep_u_max.csv
	$(SWEEP3) --param u_max=2:10:1 --param dt=0.08828 --csv $(STUDY_OUT)/sweep_u_max_dt.csv
	$(SWEEP3) --delay 0:3:0.2 --csv $(STUDY_OUT)/sweep_delay.csv
	$(SWEEP3) --param eps=0.2:1.0:0.2 --param dt_rel=0.2,0.4,0.7,1,1.4,2 \
		--csv $(STUDY_OUT)/sweep_eps_dt_rel.csv
	$(BIN)/drca-gcs sweep circle_10 --method orca --param orca_tau=1:12:1 --out $(STUDY_OUT) \
		--write $(BENCH_MD) --quiet --csv $(STUDY_OUT)/sweep_circle_10_orca_tau.csv
	$(BIN)/python bench/telemetry_cost.py --write $(BENCH_MD)
	$(BIN)/python bench/loop_latency.py --sizes 4,25,100 --write $(BENCH_MD)
	$(BIN)/python bench/loop_latency.py --sizes 100 --realtime-priority 0 --tick-sources mocap \
		--drca thesis,daemon --write $(BENCH_MD) --section loop_latency_drca
	$(BIN)/python bench/sitl_load.py --vehicles 25 50 100 200 --write $(BENCH_MD)
	$(BIN)/python bench/shard_border.py --vehicles 100 --write $(BENCH_MD)
	$(MAKE) dashboard-figure
	$(BIN)/python bench/elapsed.py --start $(BENCH_START) --write $(BENCH_MD)

# docs/figures/dashboard.png: the dashboard in headless Chromium during scenario 4 (networked).
dashboard-figure: $(STAMP) browser-deps
	$(BIN)/python bench/dashboard_figure.py --out $(STUDY_OUT)/dashboard.png

clean:
	rm -rf $(VENV) logs out .pytest_cache .hypothesis
