# HMAMP: every target installs what it needs into .venv on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
POSE_VENV  := .venv-pose
POSE_STAMP := $(POSE_VENV)/.installed
POSE_REQS  := hmamp/motion/pose-requirements.txt
BROWSER_STAMP := $(VENV)/.browser
export MUJOCO_GL ?= egl

.PHONY: install pose browser demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first, pinned: on these machines the CPU build lies on disk; a bare 'torch' pulls CUDA.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev,video]'
	touch $(STAMP)

install: $(STAMP)

# BlazePose for `hmamp motion extract --pose mediapipe`: its own venv, since the mediapipe wheel
# that carries the models needs numpy<2 (hmamp/motion/pose.py).
$(POSE_STAMP): $(POSE_REQS)
	$(PYTHON) -m venv $(POSE_VENV)
	$(POSE_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(POSE_VENV)/bin/python -m pip install --quiet -r $(POSE_REQS)
	touch $(POSE_STAMP)

pose: $(POSE_STAMP)

# Debian's Chromium and ChromeDriver for the browser test of `hmamp motion pick` (needs root/apt).
$(BROWSER_STAMP): $(STAMP)
	test -x /usr/bin/chromium || (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver)
	touch $(BROWSER_STAMP)

browser: $(BROWSER_STAMP)

demo: $(STAMP)
	$(VENV)/bin/hmamp demo --out report

test: $(STAMP) $(POSE_STAMP) $(BROWSER_STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) benchmarks/bench_dataset.py
	$(VENV)/bin/hmamp bench sim --seconds 20

clean:
	rm -rf $(VENV) $(POSE_VENV) report runs
