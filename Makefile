# cogmech: `make demo` runs the main job, `make test` runs the test suite.
# Both bootstrap what they need: the virtual environment and the FMU build.

VENV     := .venv
VPY      := $(VENV)/bin/python
STAMP    := $(VENV)/.installed
FMU_DIR  := build/fmus
FMUS     := $(FMU_DIR)/pinball_beam.fmu $(FMU_DIR)/portal_frame.fmu
# Everything an FMU is made of: a change to any of them rebuilds the FMUs.
FMU_SRC  := $(shell find fmu_build -name '*.py' -o -name '*.c' -o -name '*.h' 2>/dev/null)

# A Python >= 3.12: first one on PATH, else one installed through pyenv.
define find_python
for p in python3.12 python3.13 python3.14 python3; do \
  if command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; sys.exit(sys.version_info < (3, 12))' 2>/dev/null; then \
    command -v $$p; exit 0; fi; done; \
if command -v pyenv >/dev/null 2>&1; then \
  for v in $$(pyenv versions --bare 2>/dev/null | grep -E '^3\.(1[2-9])(\.[0-9]+)?$$' | sort -V); do \
    p="$$(pyenv root)/versions/$$v/bin/python"; \
    if [ -x "$$p" ]; then echo "$$p"; exit 0; fi; done; fi; \
exit 1
endef

.PHONY: demo test test-fast lint fmus venv system-packages clean

demo: system-packages $(STAMP) $(FMUS)
	$(VENV)/bin/cogmech demo --fmu-dir $(FMU_DIR)

test: system-packages $(STAMP) $(FMUS)
	$(VPY) -m pytest $(PYTEST_ARGS)

# the inner loop: everything but the tests marked slow (51 s with the machine busy, FMUs built)
test-fast: system-packages $(STAMP) $(FMUS)
	$(VPY) -m pytest -m 'not slow' $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

fmus: $(FMUS)

venv: $(STAMP)

# CalculiX (ccx) and its test decks, for structure files from CalculiX/Abaqus decks and their tests
# (docs/structures.md). Quick when installed; installed with apt-get where the machine allows it
# (root); else a note says how, and the tests that need ccx skip, except in CI (CI set), where they fail.
CCX_PACKAGES := calculix-ccx calculix-ccx-test
system-packages:
	@if command -v ccx >/dev/null 2>&1 && [ -d /usr/share/doc/calculix-ccx-test/examples/test ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing $(CCX_PACKAGES)"; \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(CCX_PACKAGES) >/dev/null 2>&1 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(CCX_PACKAGES); }; \
	else echo "note: CalculiX is missing; install it with: sudo apt-get install $(CCX_PACKAGES)" >&2; fi

$(STAMP): pyproject.toml constraints.txt
	@py="$$( $(find_python) )" || { echo "error: no Python >= 3.12 found on PATH or through pyenv" >&2; exit 1; }; \
	echo "using $$py"; \
	[ -x $(VPY) ] || "$$py" -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -e '.[test]' -c constraints.txt
	touch $@

$(FMU_DIR)/pinball_beam.fmu: $(STAMP) $(FMU_SRC)
	$(VENV)/bin/cogmech build beam --out $(FMU_DIR)

$(FMU_DIR)/portal_frame.fmu: $(STAMP) $(FMU_SRC)
	$(VENV)/bin/cogmech build frame --out $(FMU_DIR)

clean:
	rm -rf build
