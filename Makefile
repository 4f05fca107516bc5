# Two commands on a fresh machine: `make demo` and `make test`. Both build .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# Every folder with a package.xml is a ROS package (colcon finds the same ones).
ROS_PACKAGES := $(patsubst %/package.xml,%,$(wildcard */package.xml))

.PHONY: venv test test-fast lint demo bench soak results clean

venv: $(STAMP)

$(STAMP): requirements.txt pyproject.toml leveling_bringup/leveling_bringup/ament.py
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements.txt
	$(VENV)/bin/pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# Each ROS package folder on sys.path: from the repository root its name would otherwise
	@# import as an empty namespace package before the editable finder is asked.
	printf '%s\n' $(addprefix $(CURDIR)/,$(ROS_PACKAGES)) > "$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/t2fnn_leveling_src.pth"
	$(PY) -m leveling_bringup.ament
	@# numba compiles the plant's and the sensor's kernels once, into its disk cache: no node
	@# compiles.
	$(PY) -c "from cable_rig_sim.batch import compile_kernels; compile_kernels()"
	$(PY) -c "from angle_sensor_sim.model import compile_kernels; compile_kernels()"
	@# colcon must not take the wheels' share/<pkg>/package.xml for packages to build.
	touch $(VENV)/COLCON_IGNORE $(STAMP)

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy $(addprefix -p ,$(ROS_PACKAGES))

test: lint
	$(PY) -m pytest -q

# The inner loop: everything but the tests marked slow, under a minute.
test-fast: venv
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q -m "not slow"

demo: venv
	$(VENV)/bin/leveling-demo

# One BLAS thread: the speed targets are per core.
bench: venv
	OPENBLAS_NUM_THREADS=1 $(PY) -m tests.benchmarks $(BENCH)

# The stack and a recorder for 30 minutes with payload changes, enable cycles and restarts:
# memory, CPU, real-time factor, latency and the bag's completeness (docs/soak.md).
soak: venv
	$(PY) -m tests.soak $(SOAK_ARGS)

# The paper's protocol, the payload sweep, the powered study, the training-data levels with
# five trained models each (sessions) and docs/results.md, on the native engine and again on
# MuJoCo (the protocol, the sweep, four study conditions and the nominal pairs on both engines
# with static sensing: engine-gap). The studies resume from out/
# (docs/study.md); a change of the simulating code or the model reruns them whole. About 4
# minutes native with the sessions, and 42 on MuJoCo (29 of them the MuJoCo study, 11 the
# engine gap), on 2 cores: 46 in all on 2026-12-21 (42 on a quieter day; 71 before the
# native plant's compiled kernels).
MUJOCO_STUDY := leveling_evaluation/leveling_evaluation/experiment/study_mujoco.yaml
results: venv
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment paper --out out/paper
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment sweep --out out/sweep
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment study --out out/study
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment sessions --out out/sessions
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment paper --engine mujoco \
		--out out/mujoco/paper
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment sweep --engine mujoco \
		--out out/mujoco/sweep
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment study --spec $(MUJOCO_STUDY) \
		--out out/mujoco/study
	OPENBLAS_NUM_THREADS=1 $(VENV)/bin/leveling-experiment engine-gap --out out/mujoco/engine_gap
	$(VENV)/bin/leveling-experiment report --paper out/paper --sweep out/sweep --study out/study \
		--mujoco out/mujoco --sessions out/sessions --out docs/results.md

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache .hypothesis
