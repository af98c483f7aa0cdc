# ephem: the two commands of the README are `make demo` and `make test`.
# Each bootstraps on first use (.venv from requirements.lock, colcon build)
# and reuses both afterwards; see scripts/bootstrap.
SHELL := /bin/bash
.DEFAULT_GOAL := help
.PHONY: help bootstrap demo check test test-stress shell lint clean distclean

# Extra pytest arguments, e.g. make test PYTEST_ARGS="-k exchange -x"
PYTEST_ARGS ?=
# pytest-xdist workers (PYTEST_JOBS=0 runs in one process). make check: one per core. make test: one
# more than the cores, since its DDS tests spend much of their time waiting for other processes and
# discovery (with one worker per core the suite kept 1.6 of 2 cores busy: docs/architecture.md, "Test tiers").
PYTEST_JOBS ?=
CHECK_JOBS = $(or $(PYTEST_JOBS),auto)
TEST_JOBS = $(or $(PYTEST_JOBS),$(shell echo $$(( $$(nproc) + 1 ))))

help:
	@echo "make demo       run the main job: a short swarm trial on ROS 2, recorded and analysed (scripts/demo)"
	@echo "make check      lint, and the tests that need neither DDS nor a process of their own, not slow (every change)"
	@echo "make test       the whole suite, what CI runs (tiers: README, Tests)"
	@echo "make test-stress  the DDS tests (tests/ros, tests/robustness) with every core kept busy by the run itself"
	@echo "make shell      a bash shell with everything sourced (same as: source scripts/env.sh)"
	@echo "make bootstrap  create .venv and build the workspace (done by the others when needed)"
	@echo "make lint       ruff over the repository, mypy --strict over the five Python packages (mypy.ini)"
	@echo "make clean      remove build/ install/ log/ (keeps .venv); make distclean also removes .venv"
	@echo "scripts/run <entry_point> [args]   run any entry point (like ros2 run)"

bootstrap:
	@scripts/bootstrap

demo:
	@scripts/demo

# The tiers (README, "Tests"; markers in pytest.ini). check: lint, then every test outside the ros and
# subprocess tiers that is not slow; both run, and it fails if either does. test: everything, over pytest-xdist workers
# (each DDS test on a domain of its own, tests/conftest.py); worksteal: a worker that ran out of tests takes
# some of another's, so one long test does not leave the others idle.
check:
	@$(MAKE) --no-print-directory lint; lint=$$?; \
	  source scripts/env.sh && python -m pytest -m "not ros and not subprocess and not slow" -n $(CHECK_JOBS) $(PYTEST_ARGS); \
	  tests=$$?; [ $$lint -eq 0 ] && [ $$tests -eq 0 ]

test:
	@source scripts/env.sh && python -m pytest -n $(TEST_JOBS) --dist worksteal $(PYTEST_ARGS)

# The DDS tiers under a load of their own (one busy process per core, tests/stress_load.py): a test
# whose verdict depends on the machine's speed or load fails here before it fails in CI.
test-stress:
	@source scripts/env.sh && python -m pytest --stress-load tests/ros tests/robustness $(PYTEST_ARGS)

shell:
	@source scripts/env.sh && exec bash --rcfile <(echo '[ -f ~/.bashrc ] && source ~/.bashrc; source "$$EPHEM_ROOT/scripts/env.sh"; PS1="(ephem) $${PS1:-\$$ }"') -i

# ruff over every Python file of the repository (ruff.toml), mypy --strict over
# every Python package (mypy.ini); .ci/run runs it before the tests.
lint:
	@source scripts/env.sh && ruff check . && mypy --strict -p ephem_core -p ephem_agent -p ephem_world -p ephem_analysis -p ephem_bringup

clean:
	rm -rf build install log

distclean: clean
	rm -rf .venv .bootstrap.lock
