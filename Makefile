# The two commands of the README. Both create .venv from environment.lock on first use.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(abspath $(VENV))/bin
STAMP := $(VENV)/.installed
CORES ?= all

.PHONY: reproduce test test-fast test-reruns test-faults test-shipped test-slurm bench lint lock docs

# $(call venv,DIR,LOCK): DIR from LOCK (hashes required) plus the package, built against it.
PKG_SOURCES := pyproject.toml setup.py src/dipbalance/core/_kernel.c workflow/engine/pyproject.toml
define venv
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "$(PYTHON) not found; set PYTHON=/path/to/python3.11"; exit 1; }
	test -x $(abspath $(1))/bin/python || $(PYTHON) -m venv $(1)
	$(abspath $(1))/bin/python -m pip install --quiet --require-hashes --no-deps -r $(2)
	$(abspath $(1))/bin/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(abspath $(1))/bin/python -m pip install --quiet --no-deps --no-build-isolation \
		--config-settings editable_mode=compat -e workflow/engine
	touch $(1)/.installed
endef

$(STAMP): environment.lock $(PKG_SOURCES)
	$(call venv,$(VENV),environment.lock)

# The same environment plus the SLURM executor plugin (environment-slurm.lock), kept apart because
# Snakemake imports every installed executor plugin at each start (see requirements-slurm.in).
SLURM_VENV := .venv-slurm
SLURM_BIN := $(abspath $(SLURM_VENV))/bin
SLURM_STAMP := $(SLURM_VENV)/.installed
$(SLURM_STAMP): environment-slurm.lock $(PKG_SOURCES)
	$(call venv,$(SLURM_VENV),environment-slurm.lock)

.PHONY: slurm-env
slurm-env: $(SLURM_STAMP)

# The profile's logger shows the progress in one line; the closing summary names every output group of the study,
# read from its rules (python -m dipbalance_workflow outputs).
REPORT_HTML := results/report.html
reproduce: $(STAMP)
	PATH="$(BIN):$$PATH" snakemake --cores $(CORES)
	PATH="$(BIN):$$PATH" snakemake --cores 1 --report $(REPORT_HTML)
	@echo ""
	@PATH="$(BIN):$$PATH" python -m dipbalance_workflow outputs --html $(REPORT_HTML)

# make test: the whole suite but the exhaustive rerun matrix and the fault suite; it lists its 15 slowest tests
# at the end.
test: $(STAMP)
	PATH="$(BIN):$$PATH" python -m pytest -m "not reruns and not faults and not shipped"

# The default study with its claim sets simulated again under REPLICATE_SEEDS (report.replicate_seeds):
# the report then gives each claim's share of seeds with the same outcome and the SD across seeds.
REPLICATE_SEEDS ?= 1 2 3 4 5
comma := ,
.PHONY: replicates
replicates: $(STAMP)
	PATH="$(BIN):$$PATH" snakemake --cores $(CORES) \
		--config "report={'replicate_seeds': [$(subst $(eval) ,$(comma) ,$(strip $(REPLICATE_SEEDS)))]}"

# Without the tests that run Snakemake (marker workflow): about a minute.
test-fast: $(STAMP)
	PATH="$(BIN):$$PATH" python -m pytest -m "not workflow"

# Every config key and every library module of the tiny study against a real dry run (several minutes).
test-reruns: $(STAMP)
	PATH="$(BIN):$$PATH" python -m pytest -m reruns -s tests/test_contract.py

# The tiny study with Snakemake as it ships (every workaround off, Snakemake's own executor): the same bytes as
# the default run (tests/test_as_shipped.py, about 2.5 min; in .ci/run).
test-shipped: $(STAMP)
	PATH="$(BIN):$$PATH" python -m pytest -m shipped

# The fault suite (tests/test_faults.py, README "When something goes wrong"): Snakemake killed at three points of
# the trial phase, a full disk (injected, which make test runs too; a small tmpfs, as root), two runs in one
# directory, a worker killed mid-job, a trial file of another set or seed; each on a small study, a few minutes.
test-faults: $(STAMP)
	PATH="$(BIN):$$PATH" python -m pytest tests/test_faults.py

# The SLURM profile on a throw-away one-node cluster on this machine (root; installs slurm-wlm, munge).
test-slurm: $(SLURM_STAMP)
	PATH="$(SLURM_BIN):$$PATH" bash tests/slurm/run.sh

# make bench [ARGS=--quick | ARGS=--floors-only | ARGS="--study tiny" | ARGS="--speedup N"] (see bench/run.py);
# bench-scale: the 250-set scale sweep as the study, with its no-op and the three floors (no side by side).
bench: $(STAMP)
	PATH="$(BIN):$$PATH" python bench/run.py $(ARGS)

.PHONY: bench-scale
bench-scale: $(STAMP)
	PATH="$(BIN):$$PATH" python bench/run.py --study scale --floors-only $(ARGS)

# ruff (lint + format) and snakefmt as configured in pyproject.toml; CI runs this.
LINT_PY := src tests bench workflow/scripts workflow/engine
lint: $(STAMP)
	$(BIN)/ruff check $(LINT_PY)
	$(BIN)/ruff format --check $(LINT_PY)
	$(BIN)/snakefmt --check Snakefile workflow/rules

# Apply the formatters (what `make lint` checks).
.PHONY: format
format: $(STAMP)
	$(BIN)/ruff check --fix $(LINT_PY)
	$(BIN)/ruff format $(LINT_PY)
	$(BIN)/snakefmt Snakefile workflow/rules

# The API reference (build/api/index.html) from the numpydoc docstrings of the whole library (the public API,
# dipbalance.api, and every layer), by pdoc; a warning (a name that does not resolve, a module that does not
# import) is an error.
docs: $(STAMP)
	rm -rf build/api
	MPLBACKEND=Agg $(BIN)/python -W error -m pdoc --docformat numpy --output-directory build/api dipbalance

# Regenerate environment.lock and environment-slurm.lock from requirements*.in (needs uv: pip install uv).
lock:
	uv pip compile requirements.in --python-version 3.11 --generate-hashes -o environment.lock
	uv pip compile requirements-slurm.in -c environment.lock --python-version 3.11 --generate-hashes \
		-o environment-slurm.lock
