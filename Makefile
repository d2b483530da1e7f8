# phri-cosim: `make all` runs the main job end to end, `make test` the test suite.
# Both create a virtual environment in .venv and install the project into it.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
OUT ?= results
# the suite's worker processes (pytest-xdist; each test file runs whole in one of them):
# 2, for the 2-core machines CI runs on (docs/ci.md, "Test run time"); TEST_JOBS=0 runs
# the suite in the pytest process alone
TEST_JOBS ?= 2

# Debian packages, in two sets (README.md, "Set-up cost", says what each costs here):
# - BUILD_PACKAGES, for `make all` too: the C compiler and libc headers, for the loader shim
#   and the native FMUs (without them the build makes the plain pythonfmu FMUs and says so);
# - TEST_PACKAGES, for `make test` only: unzip (the harness), binutils (readelf, nm), cmake
#   (fmpy's source-code build), libtbb12 (Ecos, PyPI ecospy), mingw-w64 and wine (the
#   native FMUs' win64 DLLs and the test that runs them: about 1 GB installed, and a 700 MB
#   wine prefix made once in ~/.cache/phri-cosim), locales (a decimal-comma locale that
#   tests/test_csv_c.py builds with localedef).
# tests/tools.py names the tool each test needs. Installed when missing, if this is root with
# apt-get; otherwise the tests needing them skip (and under CI=true those skips fail).
BUILD_PACKAGES := gcc libc6-dev
TEST_PACKAGES := unzip binutils cmake libtbb12 gcc-mingw-w64-x86-64-win32 wine64 wine locales

.PHONY: all test lint clean build-packages debian-packages

# $(call apt-install,PACKAGES): install those of PACKAGES that are missing, when possible
define apt-install
	@command -v dpkg-query >/dev/null 2>&1 || { echo "not a Debian system: install the equivalents of $(1) yourself"; exit 0; }; \
	missing=""; for p in $(1); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing Debian packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	else \
	  echo "missing Debian packages:$$missing (not root or no apt-get: what needs them is skipped)"; \
	fi
endef

build-packages:
	$(call apt-install,$(BUILD_PACKAGES))

debian-packages: build-packages
	$(call apt-install,$(TEST_PACKAGES))

# the project and its dependencies (`make all`); the test extra on top (`make test`).
# $(call editable,EXTRAS): the editable install as a plain path .pth (setuptools' compat
# mode), not the import finder a .pth runs at every start of the interpreter (README.md,
# "Set-up cost"); setuptools calls the mode transitional: should it refuse it one day, the
# default editable install, which runs the same, only starts slower
define editable
	$(BIN)/python -m pip install --quiet --config-settings editable_mode=compat -e '.$(1)' || \
	  { echo "editable_mode=compat refused: the default editable install"; \
	    $(BIN)/python -m pip install --quiet -e '.$(1)'; }
endef

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(call editable,)
	touch $(STAMP)

$(TEST_STAMP): $(STAMP) pyproject.toml
	$(call editable,[test])
	touch $(TEST_STAMP)

all: build-packages $(STAMP)
	$(BIN)/phri-cosim build --out fmus
	$(BIN)/phri-cosim batch default --out $(OUT)/batch --save-timeseries
	$(BIN)/phri-cosim report $(OUT)/batch --out $(OUT)/report

test: debian-packages $(TEST_STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -n $(TEST_JOBS) --dist loadfile

lint: $(TEST_STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) $(OUT) fmus/*.fmu
