# Two commands set everything up on a fresh machine:
#   make run    create .venv, install, run the main job on the embedded default
#   make test   create .venv, install, run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
# CPU build where no GPU is present; override with TORCH_SPEC="torch" on a CUDA host.
TORCH_SPEC ?= torch==2.13.0
# The main job: the ROS 2 stack on the MuJoCo twin (each node its own process, on this machine only):
# calibrate the top camera, then train SAC-Aug(100) for 600 steps with automatic resets, print the returns.
RUN_ARGS ?= --calibrate --set calibration.directory=runs/quickstart/calibration \
	--set learner.out=runs/quickstart/learner --set learner.agent=sac-aug-100 --set learner.steps=600 \
	--set learner.seed_steps=200 --set learner.batch_size=64 --set learner.eval_every=0 \
	--set learner.eval_episodes=2 --set twin.real_time=false

.PHONY: venv run test bench bench-gpu lint clean

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

venv: $(VENV)/.installed

run: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
		$(VENV)/bin/sslrl up twin $(RUN_ARGS)

# Two workers, as the edit loop: one test file stays in one worker, each worker its own ROS domain
# (tests/conftest.py). The suite is about 23 min of one core's work; two workers bring it under 20 min on 2 cores.
test: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -n 2 --dist loadfile

# The edit loop: everything but the tests marked slow (real stacks, kill/resume, training smoke runs), in two
# workers (one test file stays in one worker; each worker its own ROS domain). About 80 s on 2 quiet cores.
test-fast: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest -m "not slow" -q -n 2 --dist loadfile

bench: venv
	for b in core twin calibration latency ros rainbow recording experiments serial stop view; do \
		MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) benchmarks/bench_$$b.py || exit 1; done

# Learning claims judged from the run logs (the measured budgets; exits 1 when a claim fails). BENCH_LEARNING_ARGS=
# "--budget state" for the state-SAC twin run alone, "--judge DIR --budget pixel-easy" to judge runs trained elsewhere.
bench-learning: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) benchmarks/bench_learning.py --out runs/bench-learning --budget state,reduced $(BENCH_LEARNING_ARGS)

# The GPU benchmark (one JSON object, under 6 minutes; needs a CUDA build of torch: TORCH_SPEC="torch").
# BENCH_GPU_ARGS="--quick" for about a minute, "--device cpu" to check it on a CPU host.
bench-gpu: venv
	$(PY) benchmarks/bench_gpu.py $(BENCH_GPU_ARGS)

lint: venv
	$(PY) -m ruff check .

clean:
	rm -rf $(VENV) runs
