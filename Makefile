# The two commands of the README: `make study` and `make test`. Both set up what is missing
# (Debian packages, the .venv, the package with its FMUs) and then run.
VENV := .venv
BIN := $(VENV)/bin
SYSTEM_PACKAGES := cmake g++ libeigen3-dev libsundials-dev valgrind clang-format
SOURCES := pyproject.toml $(shell find fmu_src harness continuation -type f -not -path '*/__pycache__/*' -not -path 'harness/fmus/*' 2>/dev/null)
INSTALLED := $(VENV)/.installed

.PHONY: study test system

study: $(INSTALLED)
	$(BIN)/fmubif --figures png,pdf study --out out/study --overwrite

# One BLAS thread: the tests' small dense solves only slow down when threads fight for 2 cores.
# FMUBIF_SANITIZED_FMUS (relative to this folder): NoseGear.fmu built with AddressSanitizer and
# UBSan beside the package's FMUs, for tests/test_faults_memcheck.py.
test: $(INSTALLED)
	ctest --test-dir build/wheel --output-on-failure --no-tests=error
	OPENBLAS_NUM_THREADS=1 FMUBIF_SANITIZED_FMUS=build/wheel/sanitized/fmus $(BIN)/pytest

system:
	@dpkg -s $(SYSTEM_PACKAGES) >/dev/null 2>&1 || { \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(SYSTEM_PACKAGES); }

$(BIN)/python: | system
	python3 -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

# Building the package builds the FMUs from fmu_src (scikit-build-core runs CMake).
$(INSTALLED): $(BIN)/python $(SOURCES)
	$(BIN)/pip install "scikit-build-core>=0.10" "fmpy>=0.3.20"
	$(BIN)/pip install --no-build-isolation ".[test]"
	touch $@
