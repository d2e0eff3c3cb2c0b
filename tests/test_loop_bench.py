"""`bmpuppet bench` parts on a tiny model: each measures what it says and the report shows it."""

from __future__ import annotations

import pytest

from bmpuppet.assets import EXAMPLE_CALIBRATION
from bmpuppet.control.bench import format_bench, lateness, oscillator_step, oscillator_step_in_loop, tick_compute

from loop_fakes import tiny_model_file


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return tiny_model_file(tmp_path_factory.mktemp("model"))


def test_bench_parts_measure_and_report(model):
    step = oscillator_step(model, repeats=50)
    assert step["numpy_s"] > 0 and step["torch_over_numpy"] == pytest.approx(step["torch_s"] / step["numpy_s"])
    compute = tick_compute(model, EXAMPLE_CALIBRATION, ticks=48)
    assert compute["ticks"] == 48 and 0 < compute["p50_ms"] <= compute["p99_ms"] <= compute["max_ms"] * 1.02
    watched = compute["observers"]
    assert watched["samples"] == 48 and 0 < watched["p50_ms"] <= watched["p99_ms"] <= watched["max_ms"] * 1.02
    in_loop = oscillator_step_in_loop(model, steps=3, period=0.01)
    assert in_loop["samples"] == 3 and 0 < in_loop["p50_ms"] <= in_loop["max_ms"] and in_loop["period_s"] == 0.01
    late = lateness(model, EXAMPLE_CALIBRATION, ticks=8, rounds=1)
    assert late["loop"]["samples"] == 8 and late["rounds"] == 1 and late["bare_sleep"]["samples"] == 2
    assert late["compute"]["samples"] == 8 and late["compute"]["p99_of_budget"] > 0
    assert late["observers"]["samples"] == 8
    bus = {"baud": 57_600, "n_servos": 8, "ticks": 5, "median_s": 0.0343, "floor_s": 0.0340,
           "median_over_floor": 0.0343 / 0.0340}
    report = format_bench({"machine": {"cpus": 2, "load_1min": 0.5}, "oscillator_step": step,
                           "oscillator_step_in_loop": in_loop, "tick_compute": compute, "lateness": late,
                           "bus_time": [bus]})
    assert f"numpy is {step['torch_over_numpy']:.1f}x faster" in report
    assert "over 8 real-time ticks of run --mock, in 1 rounds" in report
    assert "1.01x the floor, 82% of a tick" in report
    assert "3 steps: median" in report and "(target under 5%: " in report
    assert f"the recording's JSON line): p50 {watched['p50_ms']:.3f} ms, p99 {watched['p99_ms']:.3f} ms" in report
    assert f"observers (no recording) p99 {late['observers']['p99_ms']:.3f} ms" in report


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny model trained by train_file, and its gait set."""
    from dataclasses import replace

    from test_train import NAMES, TINY, tiny_cycles

    from bmpuppet.motion.gaitset import GaitSet, save_gaitset
    from bmpuppet.network.training.files import train_file

    folder = tmp_path_factory.mktemp("trained")
    save_gaitset(GaitSet(NAMES, 24.0, tiny_cycles()), folder / "set.npz", overwrite=False)
    train_file(folder / "set.npz", folder / "m.npz", replace(TINY, max_epochs=20, filter_epochs=20), overwrite=False)
    return folder / "m.npz", folder / "set.npz"


def test_training_bench_repeats_the_recorded_configuration_and_says_so(trained, capsys):
    from bmpuppet.cli import main

    model, data = trained
    assert main(["bench", "--training", "--model", str(model), "--data", str(data)]) == 0
    report = capsys.readouterr().out
    assert "20 epochs" in report and "of the 10-minute target; the same weights as the model file" in report


def test_training_bench_tells_when_the_weights_differ(trained, tmp_path):
    from dataclasses import replace

    from bmpuppet.network.training.benchmark import training
    from bmpuppet.network.model import load_model, save_model

    model, data = trained
    original = load_model(model)
    other_seed = {**original.metadata, "config": {**original.metadata["config"], "seed": 1}}
    save_model(replace(original, metadata=other_seed), tmp_path / "seed1.npz", overwrite=False)
    result = training(tmp_path / "seed1.npz", data)
    assert not result["same_weights"] and result["epochs"] == 20 and result["seconds"] > 0
    assert result["largest_weight_difference"] > 0 and "fit" in result["failing_checks"]


@pytest.mark.parametrize("metadata, words", [({}, "records no training configuration"),
                                             ({"config": {"hiden": 3}}, "options this version does not have")])
def test_training_bench_refuses_a_model_it_cannot_repeat_in_one_line(trained, tmp_path, capsys, metadata, words):
    from dataclasses import replace

    from bmpuppet.cli import main
    from bmpuppet.network.model import load_model, save_model

    model, data = trained
    save_model(replace(load_model(model), metadata=metadata), tmp_path / "m.npz", overwrite=False)
    assert main(["bench", "--training", "--model", str(tmp_path / "m.npz"), "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1


def test_training_bench_refuses_another_gait_set(trained, tmp_path, capsys):
    from test_train import NAMES, tiny_cycles

    from bmpuppet.cli import main
    from bmpuppet.motion.gaitset import GaitSet, save_gaitset

    model, _ = trained
    cycles = {name: cycle + 0.01 for name, cycle in tiny_cycles().items()}
    save_gaitset(GaitSet(NAMES, 24.0, cycles), tmp_path / "other.npz", overwrite=False)
    assert main(["bench", "--training", "--model", str(model), "--data", str(tmp_path / "other.npz")]) == 2
    assert "was trained on other cycles" in capsys.readouterr().err


def test_training_report_says_when_ctrl_c_cut_the_training_short():
    from bmpuppet.network.training.benchmark import format_training

    run = {"seconds": 12.3, "target_s": 600.0, "of_target": 0.0205, "epochs": 40, "targets_met": False,
           "threads": 1, "interrupted": True, "same_weights": False, "largest_weight_difference": 0.25,
           "failing_checks": ["fit", "stability"]}
    report = format_training({"machine": {"cpus": 2, "load_1min": 0.1}, "training": run})
    assert "12.3 s, 40 epochs, interrupted by Ctrl-C, no checkpoint passed every check so far" in report
    assert "2% of the 10-minute target; weights differ from the model file's by up to 0.25, and checks fail: " \
           "fit, stability" in report


def test_training_report_on_another_cpu_gives_the_difference_and_the_same_verdict():
    from bmpuppet.network.training.benchmark import format_training, verdict_ok

    run = {"seconds": 300.0, "target_s": 600.0, "of_target": 0.5, "epochs": 2000, "targets_met": True,
           "threads": 1, "interrupted": False, "same_weights": False, "largest_weight_difference": 3.1e-3,
           "failing_checks": []}
    report = format_training({"machine": {"cpus": 2, "load_1min": 0.1}, "training": run})
    assert verdict_ok(run)
    assert report.endswith("weights differ from the model file's by up to 0.0031, every check passes")


def test_fresh_training_bench_times_the_seeds_and_reports_each(trained):
    from dataclasses import replace

    from test_train import TINY

    from bmpuppet.network.training.benchmark import format_fresh, fresh_training

    _, data = trained
    run = fresh_training(data, 2, replace(TINY, seed=4, max_epochs=10, filter_epochs=10))
    assert run["seeds"]["tried"] == [4, 5] and run["epochs"] == 10 and run["seconds"] > 0
    report = format_fresh({"machine": {"cpus": 2, "load_1min": 0.1}, "fresh_training": run})
    assert "training 2 gaits (slow, fast) from scratch, 2 seed(s) side by side" in report
    assert "no checkpoint passed every check" in report
    assert "seed 4" in report and "seed 5" in report


@pytest.mark.parametrize("met, interrupted, code", [(True, False, 0), (False, False, 1), (True, True, 1)])
def test_the_fresh_training_bench_exits_1_unless_a_seed_passed_every_check(trained, monkeypatch, capsys,
                                                                            met, interrupted, code):
    from bmpuppet.cli import main
    from bmpuppet.network.training import benchmark

    _, data = trained
    run = {"seconds": 60.0, "target_s": 600.0, "of_target": 0.1, "gaits": ["slow", "fast"], "jobs": 1,
           "seeds": {"tried": [0], "winner": 0, "outcomes": [], "outcomes_up_to_epoch": None},
           "targets_met": met, "epochs": 10, "interrupted": interrupted}
    monkeypatch.setattr(benchmark, "fresh_training", lambda *args: run)
    assert main(["bench", "--training", "--fresh", "--data", str(data), "--jobs", "1"]) == code
    assert "from scratch, 1 seed(s) side by side: 60.0 s wall" in capsys.readouterr().out


def test_a_model_recorded_before_averaging_and_reach_repeats_without_them(tmp_path):
    from dataclasses import replace

    from test_train import NAMES, TINY, tiny_cycles

    from bmpuppet.motion.gaitset import GaitSet, save_gaitset
    from bmpuppet.network.model import load_model, save_model
    from bmpuppet.network.training.benchmark import FIELDS_ADDED, training
    from bmpuppet.network.training.files import train_file

    save_gaitset(GaitSet(NAMES, 24.0, tiny_cycles()), tmp_path / "set.npz", overwrite=False)
    checked = replace(TINY, max_epochs=20, filter_epochs=20, finish_goal=TINY.first_goal, check_every=5,
                      check_frames=500, average_decay=0.0, filter_clean_weight=0.0, filter_reach_weight=0.0,
                      reach_weight=0.0)   # checkpoints from the start, the last weights, no reach costs
    train_file(tmp_path / "set.npz", tmp_path / "last.npz", checked, overwrite=False)
    old = load_model(tmp_path / "last.npz")
    assert old.metadata["best_check_epoch"] is not None   # the weights kept are a checkpoint's
    recorded = {key: value for key, value in old.metadata["config"].items() if key not in FIELDS_ADDED}
    save_model(replace(old, metadata={**old.metadata, "config": recorded}), tmp_path / "old.npz", overwrite=False)
    assert training(tmp_path / "old.npz", tmp_path / "set.npz")["same_weights"]
    for field, value in (("average_decay", 0.5), ("filter_clean_weight", 4.0), ("reach_weight", 0.01)):
        later = {**old.metadata, "config": {**recorded, field: value}}
        save_model(replace(old, metadata=later), tmp_path / f"{field}.npz", overwrite=False)
        assert not training(tmp_path / f"{field}.npz", tmp_path / "set.npz")["same_weights"], field
