# Two entry points: `make run` and `make test` (ruff, then pytest). Each creates .venv when it is missing.
# `make run` installs the runtime only (numpy, no torch: quick, and small enough for a
# Raspberry Pi beside the puppet) and starts the mock puppet. `make test` (and `make install`)
# adds the `train` and `test` extras, with torch pinned to 2.13.0. Which build of it pip takes
# depends on where pip looks: from plain PyPI on Linux x86_64 it is the CUDA build (several GB);
# a machine with a CPU wheel at hand (a local wheel, or an index of CPU wheels) gets the CPU
# build. TORCH_INDEX_URL names such an index, e.g.
#   make install TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
# (empty by default: pip looks where it is configured to).
PYTHON  ?= python3
TORCH_INDEX_URL ?=
TORCH_INDEX := $(if $(TORCH_INDEX_URL),--index-url $(TORCH_INDEX_URL))
VENV    := .venv
BIN     := $(VENV)/bin
RUNTIME := $(VENV)/.runtime-stamp
STAMP   := $(VENV)/.installed-stamp

MOCAP  ?= ../shared/mocap/deepmimic
ASSETS := bmpuppet/assets

.PHONY: run test test-kernels install runtime assets figures bench clean

runtime: $(RUNTIME)
install: $(STAMP)

$(RUNTIME): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e .
	touch $(RUNTIME)

$(STAMP): $(RUNTIME)
	$(BIN)/python -m pip install $(TORCH_INDEX) torch==2.13.0
	$(BIN)/python -m pip install -e '.[train,test]'
	touch $(STAMP)

run: $(RUNTIME)
	$(BIN)/bmpuppet run --mock

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest
	$(MAKE) test-kernels

# The tests that assert what a training learned, again under each of torch's and MKL's other CPU
# kernel paths (the run above took this machine's own): another CPU rounds differently, so the
# weights differ in their last bits, and these checks must pass all the same.
KERNEL_PATHS := ATEN_CPU_CAPABILITY=default ATEN_CPU_CAPABILITY=avx2 MKL_CBWR=COMPATIBLE MKL_CBWR=AVX2
test-kernels: $(STAMP)
	for path in $(KERNEL_PATHS); do \
		echo "$$path:"; env $$path $(BIN)/python -m pytest -q -p no:cacheprovider -m kernels tests/test_train.py tests/test_train_reach.py || exit 1; \
	done

# Rebuild the shipped gait set from the three DeepMimic clips its recipe names, then retrain the
# shipped model on it (about 5 min on the 2-core machine of docs/results.md; training stops at the first
# checkpoint that passes every check of `bmpuppet evaluate`). Both commands are the README's.
assets: $(STAMP)
	test -d $(MOCAP) || { echo "no mocap clips at $(MOCAP); pass MOCAP=/path/to/deepmimic" >&2; exit 2; }
	$(BIN)/bmpuppet data build $(ASSETS)/gaits.yaml --mocap $(MOCAP) -o $(ASSETS)/gaits.npz --force
	$(BIN)/bmpuppet train --data $(ASSETS)/gaits.npz -o $(ASSETS)/model.npz --seed 0 --jobs 1 --force

# Remake every figure and GIF of the README and the manual from the shipped assets.
figures: $(RUNTIME)
	$(BIN)/bmpuppet data show $(ASSETS)/gaits.npz --gif docs/gaits.gif --force
	$(BIN)/bmpuppet render --schedule walk_a@0,run@48 -o docs/walk_to_run.gif --force
	$(BIN)/bmpuppet evaluate --plot docs/figure2.png --blend-plot docs/blends.png --force
	$(BIN)/bmpuppet draw-puppet calibration/example_puppet.yaml -o calibration/example_puppet.png --force

bench: $(STAMP)
	$(BIN)/bmpuppet bench

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .hypothesis
