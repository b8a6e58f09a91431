# Two commands on a fresh machine: `make demo`, `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: demo test test-all test-cluster bench venv clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# constraints.txt pins torch==2.13.0, the CPU wheel on this machine's disk.
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[physics,serve,test]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/visuotactile demo --out demo_out

# one test process per core (pytest-xdist), each test file in one process so its fixtures
# are built once, and one BLAS/OpenMP thread per process so the processes do not fight over
# the cores: 172 s instead of 292 s on a 2-core machine
PYTEST  := OMP_NUM_THREADS=1 $(BIN)/python -m pytest -q -n auto --dist loadfile

test: $(STAMP)
	$(PYTEST)

test-all: $(STAMP)
	VISUOTACTILE_FUZZ=long $(PYTEST) -m ''

# Ray (the cluster extra, about 80 MB) is not in the default install: this adds it and runs
# the engine tests, slow ones included, on a local Ray with 2 CPUs
test-cluster: $(STAMP)
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[cluster]'
	$(BIN)/python -m pytest -q -m '' tests/test_engine.py

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf demo_out build *.egg-info src/*.egg-info
