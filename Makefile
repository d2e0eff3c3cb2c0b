# Two entry points: `make run` and `make test`. Each creates .venv when it is missing and
# installs everything into it. torch is pinned to 2.13.0, the CPU build (a newer or unpinned
# torch pulls a CUDA build of several GB).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

MOCAP  ?= ../shared/mocap/deepmimic
ASSETS := bmpuppet/assets

.PHONY: run test install assets bench clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/bmpuppet run --mock

test: $(STAMP)
	$(BIN)/python -m pytest

# Rebuild the shipped gait set from the three DeepMimic clips, then retrain the shipped model
# on it (3 min 24 s on the README's 2-core machine). Both commands are the README's.
assets: $(STAMP)
	test -d $(MOCAP) || { echo "no mocap clips at $(MOCAP); pass MOCAP=/path/to/deepmimic" >&2; exit 2; }
	$(BIN)/bmpuppet data import $(MOCAP)/humanoid3d_walk.txt     --name walk_a -o $(ASSETS)/gaits.npz --replace
	$(BIN)/bmpuppet data import $(MOCAP)/walker_walk_forward.txt --name walk_b -o $(ASSETS)/gaits.npz --replace
	$(BIN)/bmpuppet data import $(MOCAP)/humanoid3d_run.txt      --name run    -o $(ASSETS)/gaits.npz --replace
	$(BIN)/bmpuppet train --data $(ASSETS)/gaits.npz -o $(ASSETS)/model.npz --seed 0 --goal 0.0008 --force

bench: $(STAMP)
	$(BIN)/bmpuppet bench

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .hypothesis
