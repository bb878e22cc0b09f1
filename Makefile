# suspension-cosim: build the FMUs, run the tests, run the studies.
#   make fmus                 build every FMU under models/ into fmus/
#   make test                 build, then run the whole test suite, then the design tests under two
#                             other OpenBLAS kernels (what CI runs)
#   make test-kernels         only the design tests, under two OpenBLAS kernels this CPU runs
#   make check-fmus           only the checks on the FMU artefacts
#   make fuzz                 only the fuzzing (ASan/UBSan) and valgrind checks of the FMUs
#   make scenario NAME=ch3    run scenarios/ch3.toml into results/ch3/ (JOBS=n: worker processes)
#   make bench                benchmarks (timings are measured here, never asserted in tests)
#   make clean

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

MODELS := $(patsubst models/%/variables.toml,%,$(wildcard models/*/variables.toml))
FMUS := $(patsubst %,fmus/%.fmu,$(MODELS))
# every model may include the shared headers and variable tables of models/common
RUNTIME := $(wildcard models/runtime/*) $(wildcard models/common/*) models/fmu_build.py

.PHONY: all setup fmus test test-kernels check-fmus fuzz scenario bench clean
all: fmus

setup: $(STAMP)
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@# ecos, the third-party FMI engine the tests run our FMUs in, needs Debian's libtbb12
	@ldconfig -p | grep -q libtbb.so.12 || { [ "$$(id -u)" = 0 ] && apt-get update -qq && apt-get install -y -qq libtbb12; } \
	  || echo "notice: the ecos tests need Debian's libtbb12 (apt-get install libtbb12)" >&2
	@# the memory checks of the FMUs (tests/test_fmu_valgrind.py) run them under valgrind
	@command -v valgrind >/dev/null || { [ "$$(id -u)" = 0 ] && apt-get update -qq && apt-get install -y -qq valgrind; } \
	  || echo "notice: tests/test_fmu_valgrind.py needs valgrind (apt-get install valgrind)" >&2
	touch $@

fmus: $(FMUS)

.SECONDEXPANSION:
fmus/%.fmu: $$(wildcard models/%/*) $(RUNTIME) $(STAMP)
	$(PY) models/fmu_build.py models/$* --out fmus --work build/fmu

test: fmus
	$(PY) -m pytest -q
	$(MAKE) --no-print-directory test-kernels

# numpy's OpenBLAS picks its kernels by CPU, so a search that converges under one kernel
# may not under another: the design tests run again under two others, in their own processes.
DESIGN_TESTS := tests/test_control.py tests/test_control_semi_active.py tests/test_half_car_design.py \
                tests/test_design_cli.py tests/test_ch7.py
test-kernels: fmus
	@kernels="$$($(PY) tests/blas_kernels.py --limit 2)"; \
	[ -n "$$kernels" ] || { echo "test-kernels: no selectable OpenBLAS kernel on this CPU; skipped"; exit 0; }; \
	for k in $$kernels; do echo "design tests under OPENBLAS_CORETYPE=$$k"; \
	  OPENBLAS_CORETYPE=$$k $(PY) -m pytest -q -p no:cacheprovider $(DESIGN_TESTS) || exit 1; done

check-fmus: fmus
	$(PY) -m pytest -q tests/test_fmu_artefacts.py tests/test_third_party.py

fuzz: fmus
	$(PY) -m pytest -q -s tests/test_fmu_fuzz.py tests/test_fmu_valgrind.py

scenario: fmus
	@test -n "$(NAME)" || { echo "usage: make scenario NAME=<name of a file in scenarios/>" >&2; exit 2; }
	$(PY) -m orchestrator run scenarios/$(NAME).toml --out results/$(NAME) $(if $(JOBS),--jobs $(JOBS))

bench: fmus
	$(PY) tests/benchmarks/bench_design.py
	$(PY) tests/benchmarks/bench_design_routes.py
	$(PY) tests/benchmarks/bench_half_car_design.py
	$(PY) tests/benchmarks/bench_stepping.py
	$(PY) tests/benchmarks/bench_sweeps.py
	$(PY) tests/benchmarks/bench_imports.py
	$(PY) tests/benchmarks/bench_scenario.py
	$(PY) tests/benchmarks/bench_identify.py

clean:
	rm -rf build fmus/*.fmu results
