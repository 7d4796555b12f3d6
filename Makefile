# neurofmu — the two commands a fresh machine needs are `make demo` and `make test`.
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench build clean

# The venv's interpreter is the one NeuroController.fmu records for hosts that are not Python
# processes, and tests/fmu/test_c_host.py runs the FMU in such a host: it must be a CPython
# with a shared libpython (built with --enable-shared, as pyenv's and Debian's python3 are).
# Without one the venv is removed and make stops here, naming the interpreter, rather than
# letting those tests skip: pass another one with `make PYTHON=/path/to/python3 test`.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@$(PY) fmu_controller/fmu/neurofmu_python_record.py > /dev/null || { rm -rf $(VENV); \
		echo "make: PYTHON=$(PYTHON) cannot serve NeuroController.fmu in C hosts" \
			"(above); use make PYTHON=/path/to/python3 (a CPython with a shared libpython)" >&2; \
		exit 1; }
	touch $(STAMP)

build: $(STAMP)
	$(PY) build_fmu.py

demo: $(STAMP)
	$(PY) build_fmu.py
	$(VENV)/bin/neurofmu demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m pytest -n 2 --dist loadfile

bench: $(STAMP)
	$(PY) build_fmu.py
	$(PY) -m benchmarks

lint: $(STAMP)
	$(VENV)/bin/ruff check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

clean:
	rm -rf dist build results reports .pytest_cache
