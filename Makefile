# Two commands set everything up on a fresh machine:
#   make run    create .venv, install, run the main job on the embedded default
#   make test   create .venv, install, run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
# CPU build where no GPU is present; override with TORCH_SPEC="torch" on a CUDA host.
TORCH_SPEC ?= torch==2.13.0
RUN_ARGS ?= --env dmc:cartpole-swingup --agent sac-aug-100 --steps 2000 --batch-size 64 --eval-every 1000 --eval-episodes 2 --fast-render --out runs/quickstart

.PHONY: venv run test bench lint clean

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "$(TORCH_SPEC)"
	$(PY) -m pip install -q -e ".[dev]"
	touch $@

venv: $(VENV)/.installed

run: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(VENV)/bin/sslrl train $(RUN_ARGS)

test: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) -m pytest

bench: venv
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(PY) benchmarks/bench_core.py

lint: venv
	$(PY) -m ruff check .

clean:
	rm -rf $(VENV) runs
