"""The shipped gait set and model belong together: same gaits, recorded data digest, same motion."""

import numpy as np
import pytest

from bmpuppet.assets import DEFAULT_GAITSET, DEFAULT_MODEL
from bmpuppet.cli import main
from bmpuppet.files import load_npz
from bmpuppet.motion.gaitset import load_gaitset
from bmpuppet.network.evaluation import evaluate
from bmpuppet.network.model import load_model
from bmpuppet.network.model import gaitset_digest

SETTLE_FRAMES = 240   # 10 s from rest before the comparison; evaluate checks the long run
MAX_CYCLE_MSE = 0.002  # metres squared, as in issue 3
QUICK_SETTLE = 24      # frames: one second, the paper's Figure 2 shows about 19


@pytest.fixture(scope="module")
def shipped():
    return load_model(DEFAULT_MODEL), load_gaitset(DEFAULT_GAITSET)


def best_phase_mse(frames: np.ndarray, cycle: np.ndarray) -> float:
    """MSE of one cycle's worth of frames against the cycle started at its best-matching frame."""
    return min(float(np.mean((frames - np.roll(cycle, -phase, axis=0)) ** 2)) for phase in range(len(cycle)))


def test_model_knows_the_gait_sets_gaits_in_label_order(shipped):
    model, gaitset = shipped
    assert model.gait_names == gaitset.names
    assert model.fps == gaitset.fps


def test_model_records_the_digest_of_the_shipped_gait_set(shipped):
    model, gaitset = shipped
    assert model.metadata["gaitset_sha256"] == gaitset_digest(gaitset.names, gaitset.cycles)


def test_shipped_model_meets_every_evaluation_target(shipped):
    """The README's results, as a guard: fit, period, stability, every switch phase settling
    within 48 frames (the check; the shipped model within 24), the filter, bone lengths and
    moves, the filter at every switch phase and every blend check, as `bmpuppet evaluate`
    checks them."""
    model, gaitset = shipped
    evaluation = evaluate(model, gaitset.cycles, timed=False)
    assert [name for name, ok in evaluation.checks().items() if not ok] == [] and evaluation.score() < 1
    slow = {f"{s.source} -> {s.target}": s.worst for s in evaluation.switches if s.worst > QUICK_SETTLE}
    assert slow == {}, f"switches the shipped model takes longer than {QUICK_SETTLE} frames to settle from: {slow}"


def test_generate_on_a_steady_gait_reproduces_its_cycle(shipped, tmp_path, capsys):
    model, gaitset = shipped
    for name in gaitset.names:
        cycle = gaitset.cycles[name]
        out = tmp_path / f"{name}.npz"
        assert main(["generate", "--schedule", f"{name}@0", "--frames", str(SETTLE_FRAMES + len(cycle)),
                     "-o", str(out)]) == 0
        data = load_npz(out, "generated file")
        for stage in ("markers_raw", "markers_f2"):
            mse = best_phase_mse(data[stage][SETTLE_FRAMES:], cycle)
            assert mse <= MAX_CYCLE_MSE, f"{name} {stage}: MSE {mse:.5f} m^2"


def test_generate_through_a_walk_to_run_switch_ends_on_the_run_cycle(shipped, tmp_path):
    _, gaitset = shipped
    run = gaitset.cycles["run"]
    out = tmp_path / "switch.npz"
    assert main(["generate", "--schedule", "walk_a@0,run@48", "--frames", str(48 + 96), "-o", str(out)]) == 0
    data = load_npz(out, "generated file")
    assert data["label"][47].tolist() == [1, 0, 0] and data["label"][48].tolist() == [0, 0, 1]
    assert best_phase_mse(data["markers_f2"][-len(run):], run) <= MAX_CYCLE_MSE
    assert best_phase_mse(data["markers_f2"][48 - len(run):48], run) > MAX_CYCLE_MSE
