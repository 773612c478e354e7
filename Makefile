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
	# the CommonRoad-CriMe cross-check's closure, without its protobuf pin (pyproject `crime`)
	$(PY) -m pip install -q --no-deps commonroad-crime==0.4.5 commonroad-io==2024.3 commonroad-drivability-checker==2025.3.1 commonroad-clcs==2025.2.0 commonroad-reach==2025.2.0 commonroad-route-planner==2025.1.0 commonroad-vehicle-models==3.0.2 omegaconf==2.4.0 casadi==3.8.2 osqp==0.6.7.post3 qdldl==0.1.9.post1 Polygon3==3.0.9.1 rtree==1.4.1 lxml==6.2.1 iso3166==3.0.0 ImageIO==2.38.2 opencv-python==4.14.0.94 seaborn==0.13.2 tqdm==4.70.2 Cython==3.3.2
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
