# The two contract commands: `make demo` and `make test`. Both bootstrap .venv idempotently.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export RERUN_ANALYTICS ?= 0
export MPLBACKEND ?= Agg

.PHONY: demo test lint bench bench-speed proto clean-venv

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sffaudit demo --force

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadfile

lint: $(STAMP)
	$(VENV)/bin/ruff check sffaudit simulator tests

bench: $(STAMP)
	$(VENV)/bin/sffaudit bench table

bench-speed: $(STAMP)
	$(VENV)/bin/sffaudit bench speed

# Regenerate the committed protobuf module from the .proto file.
proto: $(STAMP)
	$(PY) -m grpc_tools.protoc -Isffaudit/log/proto --python_out=sffaudit/log/proto sffaudit/log/proto/sffaudit.proto

clean-venv:
	rm -rf $(VENV)
