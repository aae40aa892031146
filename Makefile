# Quick start: `make run` and `make test`. Both install into .venv first if needed.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install bytecode run test bench wisdom clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip "setuptools>=77"
	$(PY) -m pip install -q -e '.[test]'
	bash .ci/install-evolver
	touch $(STAMP)

install: $(STAMP) bytecode

# The project's own modules compiled once, as pip does for installed packages: every command would
# otherwise compile them again where bytecode is not written (PYTHONDONTWRITEBYTECODE; 40 ms a command).
bytecode: $(STAMP)
	$(PY) -m compileall -q mesofoam calibrate benchmarks

run: install
	$(VENV)/bin/mesofoam run runs/default.toml

test: install
	$(PY) -m pytest -q -n 2  # both cores (pytest-xdist); one test file: .venv/bin/python -m pytest FILE

bench: install
	$(PY) -m benchmarks

# FFTW's plans for the lattice's transforms, measured on this machine and shipped in the package
# (mesofoam/lattice/fftw_wisdom.json; lattice/fft.py): again after pyFFTW brings another FFTW
wisdom: install
	$(PY) -c "from mesofoam.lattice.fft import write_wisdom; w = write_wisdom(); print(w['fftw'], w['sizes'])"

clean:
	rm -rf $(VENV) build *.egg-info
