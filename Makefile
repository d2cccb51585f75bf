# aclab — two commands: `make run` and `make test`.  Everything else is set up on demand.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
HOST   ?= 127.0.0.1
PORT   ?= 8000

.PHONY: run test test-fast lint setup chromium postgres faketime compose db bench clean lock

$(PY):
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "aclab needs Python 3.11 ($(PYTHON)) on PATH"; exit 1; }
	$(PYTHON) -m venv $(VENV)

# Re-install only when pyproject.toml or constraints.txt changes (or the venv is new).  The versions come
# from constraints.txt (the lock), generated from the pins in pyproject.toml by `make lock`.
$(STAMP): pyproject.toml constraints.txt | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[test]'
	touch $@

setup: $(STAMP)

# Browser tests use Debian's Chromium (never `playwright install`).
chromium:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian's chromium for the browser tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# The store tests also run against a real PostgreSQL server they start themselves (tests/pg.py):
# Debian's postgresql package provides initdb / pg_ctl under /usr/lib/postgresql/*/bin.
postgres:
	@ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1 || { \
	  echo "installing Debian's postgresql for the PostgreSQL tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null; }

# The multi-station tests run one station with a skewed clock (tests/api/test_stations.py): Debian's faketime
# package provides libfaketime.
faketime:
	@ls /usr/lib/*/faketime/libfaketime.so.1 >/dev/null 2>&1 || { \
	  echo "installing Debian's faketime for the multi-station tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq faketime >/dev/null; }

# Debian's Compose (v1, `docker-compose`; bookworm packages no v2 plugin) checks docker-compose.yml with
# `docker-compose config` (tests/unit/test_deployment.py); no Docker engine is needed for that.
compose:
	@command -v docker-compose >/dev/null 2>&1 || docker compose version >/dev/null 2>&1 || { \
	  echo "installing Debian's docker-compose for the compose-file test"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends docker-compose >/dev/null; }

# On 127.0.0.1 a fresh install gets an operator (ACLAB_OPERATOR_PASSWORD or the printed dev password).
db: setup
	$(VENV)/bin/aclab init-db $(if $(filter 127.0.0.1 localhost,$(HOST)),--dev-operator,)

run: setup db
	ACLAB_AUTO_COHORT=1 $(VENV)/bin/aclab serve --host $(HOST) --port $(PORT)

# The whole suite on TEST_WORKERS pytest-xdist workers (2: the machines have two cores), each test file kept on
# one worker (--dist loadfile: a module's server and fixtures are made once); TEST_WORKERS=0 runs it serially.
TEST_WORKERS ?= 2
test: setup chromium postgres faketime compose
	$(PY) -m pytest $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

# The developer's short loops (CI runs the whole `make test`).
test-fast: setup
	$(PY) -m pytest tests/unit -m "not slow and not browser" -q

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy
	$(VENV)/bin/lint-imports

bench: setup
	@for f in bench/bench_*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

# After changing a pin in pyproject.toml: install from the pins alone, then write the lock from what got installed.
lock: | $(PY)
	$(PY) -m pip install -q -e '.[test]'
	$(PY) -m backend.lock
	touch $(STAMP)

clean:
	rm -rf $(VENV) .pytest_cache
