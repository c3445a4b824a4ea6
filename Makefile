# famula: build, run and test. `make help` lists the targets.
#
#   make reproduce [PROFILE=full|teach|quick|smoke] [ONLY=03]  execute the notebooks into notebooks/executed/ (full) or
#                                                       build/executed/<profile>/ (any other profile)
#   make test                                           pytest over tests/ and nbval over every notebook (smoke
#                                                       profile), one session on every core
#   make lab                                            JupyterLab on notebooks/ (the .py sources open as notebooks)

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.stamp
LOCK := environment.lock
PROFILE ?= full
TEST_PROFILE ?= smoke
ONLY ?=
WORKERS ?= 2
# make test: one pytest session over tests/ and the notebooks (nbval), in processes (pytest-xdist), one per core up to 4
# (nproc without OMP_NUM_THREADS, which it would obey); TEST_WORKERS=0 or 1 runs it in one process. Files whole, in
# collection order: the long test first, then the notebooks (each whole in one process; 07 reads 03's results file
# where it is there, written atomically), then the other test files (tests/conftest.py).
TEST_WORKERS ?= $(shell n=$$(env -u OMP_NUM_THREADS -u OMP_THREAD_LIMIT nproc 2>/dev/null || echo 1); echo $$(( n < 4 ? n : 4 )))
XDIST = $(if $(filter-out 0 1,$(or $(strip $(TEST_WORKERS)),1)),-n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder)
BUILD := build
# TORCH=cpu: torch comes from the lock (torch==2.13.0+cpu). TORCH=preinstalled: you installed torch 2.13.0 for your
# CUDA into .venv yourself (see README, Dependencies); setup installs the lock without its torch entry and allows the
# nvidia-* packages that a CUDA build brings.
TORCH ?= cpu
# Where the CPU build of torch comes from: a local folder of wheels where it holds one (this project's machines), else
# PyTorch's CPU index as an extra index (hashes are still required: the lock pins the same file's hash; no CUDA
# package can come in, and `make setup` checks that none did).
WHEELS ?= /opt/wheels
TORCH_CPU_INDEX ?= https://download.pytorch.org/whl/cpu
TORCH_SOURCE := $(if $(wildcard $(WHEELS)/torch-2.13.0+cpu-*.whl),--find-links $(WHEELS),--extra-index-url $(TORCH_CPU_INDEX))
LOCK_NO_TORCH := $(BUILD)/environment-without-torch.lock
# INSTALLER=uv (the default): uv, pinned with its hashes in tools.lock and installed into .venv by pip, installs the
# lock (the same files: hashes required) in parallel and byte-compiles it on every core: make setup 28 s against
# pip's 90 s here (docs/dependencies.md). It reads PyPI (and UV_INDEX_URL / UV_EXTRA_INDEX_URL where set), not pip's
# configuration; --index-strategy unsafe-best-match reads every index for every package as pip does. Where uv cannot
# install the lock, pip installs it instead, with its own configuration. INSTALLER=pip: pip only, as before.
INSTALLER ?= uv
TOOLS_LOCK := tools.lock
UV := $(VENV)/bin/uv
INSTALLER_STAMP = $(VENV)/.installer-$(INSTALLER)
PIP_FILTER := 2> >(grep -v "is ignored: it is neither a file" >&2)
PIP_LOCK = $(PY) -m pip install --quiet --require-hashes
ifeq ($(INSTALLER),pip)
INSTALL = $(PY) -m pip install --quiet
INSTALL_LOCK = $(PIP_LOCK)
INSTALL_END = $(PIP_FILTER)
OR_PIP =
else
INSTALL = $(UV) pip install --python $(PY) --quiet
INSTALL_LOCK = $(INSTALL) --require-hashes --compile-bytecode --index-strategy unsafe-best-match
INSTALL_END =
OR_PIP = || { echo "make setup: uv could not install the lock (above); pip installs it instead" >&2; \
	  $(PIP_LOCK) $(1) $(PIP_FILTER); }
endif

# The kernels (papermill, nbval) and the tests inherit these: a repo-local torch.compile cache, one OpenMP thread per
# process, a repo-local IPython dir (no startup files from the user's home change a result).
export TORCHINDUCTOR_CACHE_DIR := $(CURDIR)/$(BUILD)/inductor-cache
export OMP_NUM_THREADS := 1
export IPYTHONDIR := $(CURDIR)/$(BUILD)/ipython
export JUPYTER_PREFER_ENV_PATH := 1
export PYDEVD_DISABLE_FILE_VALIDATION := 1
# Kernel connection files and the server's cookie secret go to build/ too, not to ~/.local/share/jupyter (so
# `jupyter server list` run outside make does not see the `make lab` server).
export JUPYTER_RUNTIME_DIR := $(CURDIR)/$(BUILD)/jupyter-runtime
# The behaviour fingerprint's two costly parts, kept per source digest and machine (famula_lib/experiments/runs/
# provenance.py): a notebook's kernel or a test process that finds them skips seconds of computing.
export FAMULA_FINGERPRINT_CACHE := $(CURDIR)/$(BUILD)/fingerprint-cache

# `make lab` only: jupyter configuration (jupytext as the default viewer of .py files, lab workspaces) in build/, not
# in the user's home.
LAB_CONFIG := $(CURDIR)/$(BUILD)/jupyter-config

.PHONY: help setup lock lock-without-torch reproduce publish-teach sweep studies test lab lab-config bench clean lint site \
	site-browser-check

help:
	@echo "make setup       .venv from $(LOCK) (re-run when the lock changes)"
	@echo "make reproduce   execute every notebook (PROFILE=$(PROFILE); ONLY=NN for one) into notebooks/executed/"
	@echo "                 (PROFILE=full) or build/executed/<profile>/ (any other profile)"
	@echo "make publish-teach  after make reproduce PROFILE=teach: its section notebooks into notebooks/executed/teach/"
	@echo "                 (committed; the site shows them beside the full ones)"
	@echo "make sweep       train every setting as tasks (BACKEND=local|dask, WORKERS=$(WORKERS), CHUNK_RUNS=runs per task)"
	@echo "make studies     the pre-registered runs of issues 'trust' and 'robust' (python -m famula_lib plan STUDY --run):"
	@echo "                 one command at a time: committed records are skipped, an interrupted run resumes; from nothing ~25 h of one core"
	@echo "make test        pytest tests/ and nbval over every notebook with PROFILE=$(TEST_PROFILE), in one session"
	@echo "make lab         JupyterLab on notebooks/"
	@echo "make site        the executed notebooks, README and paper_results as an offline website in build/site/"
	@echo "make site-browser-check   open build/site in headless Chromium (system package) and check figures, math,"
	@echo "                 tables (none left as raw markdown) and code lines (wrapped, not clipped) on every page"
	@echo "make bench       run bench/*.py"
	@echo "make lint        ruff check"
	@echo "make lock        recompile $(LOCK) from requirements.in and $(TOOLS_LOCK) from tools.in (uv)"
	@echo "make clean       remove build/ and .venv/"

setup: $(STAMP)

# The venv and the installer in it (for uv: pip installs it from tools.lock, pinned and hashed).
.PRECIOUS: $(VENV)/.installer-%
$(VENV)/.installer-%: $(TOOLS_LOCK)
	$(if $(filter uv pip,$*),,$(error INSTALLER must be uv or pip, not '$*'))
	@$(PYTHON) -c 'import sys; v = sys.version_info[:2]; sys.exit(0 if v == (3, 11) else \
	  f"$(LOCK) is compiled for Python 3.11; $(PYTHON) is {v[0]}.{v[1]}: run make PYTHON=python3.11 setup")'
	@test -x $(PY) || { echo "creating $(VENV)"; $(PYTHON) -m venv $(VENV); }
	$(if $(filter uv,$*),$(PIP_LOCK) -r $(TOOLS_LOCK) $(PIP_FILTER))
	@touch $@

# Stale = the lock (or pyproject.toml, which names the package) is newer than the stamp. An existing venv is updated
# in place (so a running kernel keeps working); `make clean setup` rebuilds it from nothing.
$(STAMP): $(LOCK) $(INSTALLER_STAMP) pyproject.toml
ifeq ($(TORCH),cpu)
	$(INSTALL_LOCK) $(TORCH_SOURCE) -r $(LOCK) $(INSTALL_END) $(call OR_PIP,$(TORCH_SOURCE) -r $(LOCK))
else ifeq ($(TORCH),preinstalled)
	@$(PY) -c 'import torch; assert torch.__version__.split("+")[0] == "2.13.0", torch.__version__' || { \
	  echo "error: TORCH=preinstalled needs torch 2.13.0 installed in $(VENV) first (README, Dependencies)" >&2; exit 1; }
	@mkdir -p $(BUILD)
	awk '/^[^ #]/ {skip = ($$0 ~ /^torch==/)} !skip' $(LOCK) > $(LOCK_NO_TORCH)
	@# uv would ask for a hash of the installed torch too (a dependency of stable-baselines3): the lock names every
	@# package, so uv installs exactly those without resolving them again, and pip check checks that they fit
	$(INSTALL_LOCK) $(if $(filter pip,$(INSTALLER)),,--no-deps) -r $(LOCK_NO_TORCH) $(INSTALL_END) \
	  $(call OR_PIP,-r $(LOCK_NO_TORCH))
	$(PY) -m pip check
else
	$(error TORCH must be cpu or preinstalled, not '$(TORCH)')
endif
	$(INSTALL) --no-deps --no-build-isolation -e . $(INSTALL_END)
	@if [ "$(TORCH)" = cpu ] && $(PY) -m pip list --format=freeze 2>/dev/null | grep -i nvidia; then \
	  echo "error: NVIDIA packages were installed into $(VENV) (above): the lock must pin the CPU build of torch" >&2; \
	  exit 1; fi
	@$(PY) -c 'import famula_lib.artifact.pipeline' || { echo "error: famula_lib does not import from $(VENV)" >&2; exit 1; }
	@sha256sum $(LOCK) | cut -d" " -f1 > $(STAMP)  # the lock this venv was built from (sweep workers check it)
	@echo "$(VENV) is up to date with $(LOCK)"

# The lock without its torch entry (which spans several lines: name, hashes, comments), for a CUDA build of torch.
lock-without-torch:
	@mkdir -p $(BUILD)
	awk '/^[^ #]/ {skip = ($$0 ~ /^torch==/)} !skip' $(LOCK) > $(LOCK_NO_TORCH)
	@echo "wrote $(LOCK_NO_TORCH)"

lock: $(VENV)/.installer-uv
	$(UV) pip compile --generate-hashes --python-version 3.11.7 --find-links $(WHEELS) requirements.in -o $(LOCK)
	$(UV) pip compile --generate-hashes --python-version 3.11.7 tools.in -o $(TOOLS_LOCK)

# BACKEND=local|dask: train as a sweep of tasks (famula_lib/experiments/runs/sweep.py) of CHUNK_RUNS runs each (default: a
# setting per task) on a process pool or a Dask LocalCluster (127.0.0.1 only) of $(WORKERS) processes; `make sweep`
# runs just that training step. Unset (the default), `make reproduce` trains with `famula_lib train` as before.
BACKEND ?=
CHUNK_RUNS ?=
SWEEP = sweep --backend $(or $(BACKEND),local) $(if $(CHUNK_RUNS),--chunk-runs $(CHUNK_RUNS))

# Both worlds of paper_results.md, each with the sensitivity study that goes with it (`--sensitivity`): the first
# Table I's world (`--world plausible`), then the world the learnability rule chose (the commands' default world;
# at PROFILE=full its study is profile sensitivity_long, a replay of 100,000). The chosen world always trains as a
# sweep with the compiled update, as its committed records and chunks were made: a sweep keeps the finished chunks
# it finds (committed ones included) and trains only the missing runs.
CHOSEN_WORLD_TRAINING = $(SWEEP) --compile --profile $(PROFILE) --workers $(WORKERS) --sensitivity
sweep: setup
	$(PY) -m famula_lib $(SWEEP) --world plausible --profile $(PROFILE) --workers $(WORKERS) --sensitivity
	$(PY) -m famula_lib $(CHOSEN_WORLD_TRAINING)

# The training runs first, all settings spread over $(WORKERS) processes, in both worlds (the notebooks then load
# their records; what is committed is loaded, not retrained; ONLY=NN skips this step and runs just those notebooks,
# training what they need themselves). Then every committed record is checked against the code that runs now
# (provenance --check: the notebooks read records without running the learner, so a stale one stops it here).
# PROFILE=teach trains only what notebooks 05-07 show at that profile: every setting small in TEACH_WORLD with the
# teach variant (famula_lib.experiments.registry.settings.TEACH; a test holds the two equal), and reads the rest.
TEACH_WORLD := drive_100mN
TEACH = $(filter teach,$(PROFILE))
# The studies beside Table I, each its pre-registered plan in order (registry/trust_plan.py, registry/multiverse_plan.py;
# `python -m famula_lib plan STUDY` prints it): every sweep keeps what is recorded and resumes from its checkpoint.
# make reproduce then reads their records (notebook 08's sections "Is it our code?" and "Is it our world?").
studies: setup
	$(PY) -m famula_lib plan trust --run
	$(PY) -m famula_lib plan multiverse --run

reproduce: setup
	@mkdir -p $(IPYTHONDIR) $(JUPYTER_RUNTIME_DIR)
	$(if $(ONLY)$(TEACH),,$(PY) -m famula_lib $(if $(BACKEND),$(SWEEP),train) --world plausible --profile $(PROFILE) --workers $(WORKERS) --sensitivity)
	$(if $(ONLY)$(TEACH),,$(PY) -m famula_lib $(CHOSEN_WORLD_TRAINING))
	$(if $(ONLY),,$(if $(TEACH),$(PY) -m famula_lib train --world $(TEACH_WORLD) --profile teach --variant teach --batch --workers $(WORKERS)))
	$(PY) -m famula_lib provenance --check results
	$(PY) -m famula_lib.artifact.pipeline run --profile $(PROFILE) $(if $(ONLY),$(foreach n,$(ONLY),--only $(n)))

# The teach profile's section notebooks (those that train at teach, famula_lib/artifact/outputs.py), copied from
# build/executed/teach/ into the committed notebooks/executed/teach/ with a note on each; refused unless they were
# executed with PROFILE=teach from committed code.
publish-teach: setup
	$(PY) -m famula_lib.artifact.pipeline publish-teach --from $(BUILD)/executed/teach

test: setup
	@mkdir -p $(IPYTHONDIR) $(JUPYTER_RUNTIME_DIR)
	$(PY) -m famula_lib.artifact.pipeline nbval-prepare --profile $(TEST_PROFILE) --out-dir $(BUILD)/nbval
	$(PY) -m pytest -p no:cacheprovider $(XDIST) --nbval-lax --nbval-current-env \
	  --nbval-sanitize-with tests/nbval_sanitize.cfg tests/ $(BUILD)/nbval

# JupyterLab's configuration for `make lab`, in build/: jupytext opens the .py sources as notebooks, and the news
# prompt (JupyterLab 4 asks on first start whether to fetch news) is answered "never" with no update checks.
LAB_SETTINGS := $(LAB_CONFIG)/lab/user-settings/@jupyterlab/apputils-extension
lab-config: setup
	@mkdir -p $(LAB_SETTINGS)
	@JUPYTER_CONFIG_DIR=$(LAB_CONFIG) $(VENV)/bin/jupytext-config set-default-viewer python > /dev/null
	@printf '{"fetchNews": "false", "checkForUpdates": false}\n' > $(LAB_SETTINGS)/notification.jupyterlab-settings
	@echo "JupyterLab configuration in $(LAB_CONFIG)"

lab: lab-config
	JUPYTER_CONFIG_DIR=$(LAB_CONFIG) $(VENV)/bin/jupyter lab --allow-root --no-browser --ip=127.0.0.1 \
	  --LabApp.news_url=None --LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate notebooks/

# The offline site: renders the committed executed notebooks (nothing is executed), README.md and paper_results.md
# with Sphinx + myst-nb, MathJax from a local copy; then checks every page, image and internal link, and that every
# markdown table (notebook outputs included) became a <table>.
site: setup
	$(PY) -m famula_lib.artifact.site build --out $(BUILD)/site

# Every page in headless Chromium: figures decode, equations typeset, each page shows at least as many <table> as its
# source has markdown tables and none left as text, no code block is clipped.
site-browser-check: site
	$(PY) -m famula_lib.artifact.site_browser --site $(BUILD)/site

bench: setup
	@if ! compgen -G "bench/*.py" > /dev/null; then echo "no bench/*.py"; exit 0; fi; \
	for script in bench/*.py; do echo "== $$script"; $(PY) $$script; done

lint: setup
	$(VENV)/bin/ruff check famula_lib tests bench

clean:
	rm -rf $(BUILD) $(VENV)
