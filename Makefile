# slopeland: `make verify` runs the default verification campaign, `make test` the whole test suite.
# Both create .venv with python3 on first use and (re)install the project into it when pyproject.toml changes.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: test verify lint format fmu bench bench-falsify paper clean system-deps

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip "setuptools>=77" wheel
	$(PY) -m pip install -q -e '.[test]'
	@touch $(STAMP)

# Debian packages the browser and viewer tests need (they fail without them, never skip): Chromium and its
# driver (tests/test_report_page.py, tests/test_report_clicks.py), and the software Vulkan driver (Mesa's
# lavapipe) on which the real Rerun viewer renders headless (tests/test_recording.py's `view --at` test)
SYSTEM_PACKAGES := chromium chromium-driver mesa-vulkan-drivers libvulkan1
system-deps:
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null && \
	  ls /usr/share/vulkan/icd.d/lvp_icd.*.json >/dev/null 2>&1 || { \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	    $(SYSTEM_PACKAGES) >/dev/null; }

# the suite on every core (pytest-xdist; tests sharing a module-scoped run stay on one worker: --dist loadgroup),
# with Python's default of caching bytecode (__pycache__/, ignored by git) even where the environment turns it off
# (PYTHONDONTWRITEBYTECODE): the suite starts many Python processes (CLI runs, fork servers, xdist workers),
# and without the cache each compiled the project's sources afresh (6.5 and 7.4 s more wall time, two pairs here)
test: $(STAMP)
	$(VENV)/bin/ruff check .
	env -u PYTHONDONTWRITEBYTECODE $(PY) -m pytest -q -n auto --dist loadgroup

verify: $(STAMP)
	$(VENV)/bin/slopeland verify --out $(OUT)/verify

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

fmu: $(STAMP)
	$(VENV)/bin/slopeland fmu build

bench: $(STAMP)
	$(PY) benchmarks/bench_fmu_step.py
	$(PY) benchmarks/bench_closed_loop.py
	$(PY) benchmarks/bench_probe.py
	$(PY) benchmarks/bench_startup.py
	$(PY) benchmarks/bench_recording.py
	$(PY) benchmarks/bench_campaign.py

# by hand, not in CI: tens of minutes (docs/falsification.md); `pip install -e '.[falsify-extra]'` adds PSY-TaLiRo
bench-falsify: $(STAMP)
	$(PY) benchmarks/bench_falsify.py --out $(OUT)/bench/falsify.json

clean:
	rm -rf build $(OUT)
