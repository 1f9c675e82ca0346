# Set-up and main entry points. `make repro` and `make test` create .venv when it is missing or
# when the pinned requirements changed; a second run skips the install.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed-$(shell cat requirements.txt requirements.lock | sha1sum | cut -c1-12)
export PYTHONPATH := $(CURDIR)
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)

.PHONY: venv repro test test-fast bench gpu-check lint ui server server-stop clean

$(STAMP): requirements.txt requirements.lock
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet "pip==26.0"
	$(VENV)/bin/python -m pip install --quiet -r requirements.txt -c requirements.lock
	@rm -f $(VENV)/.installed-*
	@touch $(STAMP)

venv: $(STAMP)

repro: venv
	$(VENV)/bin/dvc repro

# Both on the 2 cores (pytest-xdist, -n 2): a test file at a time to whichever worker is free (--dist loadfile: a
# module's fixtures are built once), the files with slow tests first (tests/conftest.py orders them; --no-loadscope-reorder
# keeps that order), so the quick files fill the end of the run.
test: venv
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=15   # the 15 slowest tests listed at the end (where the suite's time goes)

# Without the tests marked slow (every test that trains or starts a subprocess).
test-fast: venv
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder -m "not slow"

bench: venv
	$(VENV)/bin/python -m benchmarks.run

# Figures of an NVIDIA GPU (bf16, channels-last, one palpation paper-size fold, streaming); without one it says so.
gpu-check: venv
	$(VENV)/bin/python -m benchmarks.gpu.check --fold

lint: venv
	$(VENV)/bin/ruff check .

# The local mlflow UI on the SQLite store; PORT= another port (default 5001: the tracking server of `make server` has 5000).
# exec: make's child is the mlflow process itself, so one SIGTERM (or Ctrl-C) ends it and its workers.
PORT ?= 5001
ui: venv
	exec $(VENV)/bin/mlflow ui --backend-store-uri sqlite:///mlflow.db --port $(PORT) --workers 1

# A tracking server for a team: PostgreSQL backend store + served artifacts under .server/ (ops/tracking_server.py);
# SERVER_ARGS: more mlflow server options, e.g. SERVER_ARGS="--allowed-hosts mlflow.lab,mlflow.lab:5000" for clients using a host name.
server: venv
	$(VENV)/bin/python -m ops.tracking_server --data .server --host 0.0.0.0 --port 5000 $(SERVER_ARGS)

server-stop: venv
	$(VENV)/bin/python -m ops.tracking_server --data .server --stop

clean:
	rm -rf outputs multirun lightning_logs
