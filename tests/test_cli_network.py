"""`bmpuppet train` and `bmpuppet evaluate` from the command line: files, JSON, and one-line errors."""

import json

import numpy as np
import pytest
from test_train import NAMES, tiny_cycles

from bmpuppet.cli import main
from bmpuppet.motion.gaitset import GaitSet, save_gaitset


def train_tiny(data, model, *extra):
    """Three epochs of a tiny network: it passes no check, so the command exits 1."""
    return main(["train", "--data", str(data), "-o", str(model), "--hidden", "8", "--filter-hidden", "4",
                 "--max-epochs", "3", "--seed", "2", "--jobs", "1", *extra])


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("trained")
    data = folder / "set.npz"
    save_gaitset(GaitSet(NAMES, 24.0, tiny_cycles()), data, overwrite=False)
    model = folder / "m.npz"
    assert train_tiny(data, model) == 1
    return data, model


def test_train_writes_model_and_loss_curve_and_says_so(tmp_path, capsys):
    data = tmp_path / "set.npz"
    save_gaitset(GaitSet(NAMES, 24.0, tiny_cycles()), data, overwrite=False)
    model = tmp_path / "m.npz"
    assert train_tiny(data, model) == 1
    out = capsys.readouterr().out
    assert f"wrote {model}" in out and "m.loss.png" in out
    assert "no checkpoint passed every check" in out
    assert "FAIL fit (MSE goal 0.001): slow " in out and "; fast " in out and "Try more seeds" in out
    assert (tmp_path / "m.loss.png").read_bytes().startswith(b"\x89PNG")
    assert model.stat().st_size > 0


def test_train_refuses_to_overwrite_without_force(trained, capsys):
    data, model = trained
    before, inode = model.read_bytes(), model.stat().st_ino
    code = main(["train", "--data", str(data), "-o", str(model), "--hidden", "8", "--max-epochs", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "exists; pass --force" in err and len(err.strip().splitlines()) == 1
    assert model.read_bytes() == before
    assert train_tiny(data, model, "--force") == 1
    assert model.stat().st_ino != inode


def test_evaluate_json_reports_every_check_and_fails_an_untrained_model(trained, capsys, tmp_path):
    data, model = trained
    capsys.readouterr()
    figure = tmp_path / "fig2.png"
    code = main(["evaluate", "--model", str(model), "--data", str(data), "--json", "--plot", str(figure)])
    report = json.loads(capsys.readouterr().out)
    assert code == 1 and report["checks"]["fit"] is False
    assert set(report["checks"]) >= {"switches_settle", "no_teleport", "bones_keep_length", "filter_smooths_switch"}
    assert [g["name"] for g in report["gaits"]] == list(NAMES)
    assert figure.read_bytes().startswith(b"\x89PNG")


def test_evaluate_draws_the_blends_and_reports_them_in_json(trained, capsys, tmp_path):
    data, model = trained
    capsys.readouterr()
    figure = tmp_path / "blends.png"
    main(["evaluate", "--model", str(model), "--data", str(data), "--json", "--blend-plot", str(figure)])
    report = json.loads(capsys.readouterr().out)
    assert [b["label"] for b in report["blends"]["blends"]] == ["slow:0.75+fast:0.25", "slow:0.5+fast:0.5",
                                                                "slow:0.25+fast:0.75"]
    assert {"blends_settle", "blend_period_between", "filter_every_phase_median"} <= set(report["checks"])
    assert len(report["filter_every_phase"]["switches"]) == 2
    assert figure.read_bytes().startswith(b"\x89PNG")


def test_evaluate_measures_the_blends_between_the_checked_weights_with_a_finer_step(trained, capsys):
    data, model = trained
    capsys.readouterr()
    main(["evaluate", "--model", str(model), "--data", str(data), "--json", "--blend-step", "0.1"])
    report = json.loads(capsys.readouterr().out)["blends"]
    assert report["definitions"]["weights"] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert [b["weight"] for b in report["blends"]] == report["definitions"]["weights"]
    assert report["blends"][4]["label"] == "slow:0.5+fast:0.5"


@pytest.mark.parametrize("step", ["0", "0.6", "-0.1"])
def test_a_blend_step_outside_0_to_one_half_is_one_line_before_evaluating(trained, capsys, step):
    data, model = trained
    assert main(["evaluate", "--model", str(model), "--data", str(data), "--blend-step", step]) == 2
    err = capsys.readouterr().err
    assert "a blend step must lie in (0, 0.5]" in err and len(err.strip().splitlines()) == 1


def test_evaluate_refuses_to_replace_a_figure_without_force_before_evaluating(trained, capsys, tmp_path):
    data, model = trained
    figure = tmp_path / "blends.png"
    figure.write_bytes(b"mine")
    assert main(["evaluate", "--model", str(model), "--data", str(data), "--blend-plot", str(figure)]) == 2
    err = capsys.readouterr().err
    assert "exists; pass --force" in err and len(err.strip().splitlines()) == 1
    assert figure.read_bytes() == b"mine"


def test_evaluate_refuses_a_gait_set_the_model_was_not_trained_on(trained, capsys, tmp_path):
    _, model = trained
    other = tmp_path / "other.npz"
    cycles = {name: cycle + 0.01 for name, cycle in tiny_cycles().items()}
    save_gaitset(GaitSet(NAMES, 24.0, cycles), other, overwrite=False)
    assert main(["evaluate", "--model", str(model), "--data", str(other)]) == 2
    assert "trained on other cycles" in capsys.readouterr().err


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 not really a zip", np.zeros(3).tobytes()])
def test_a_damaged_model_file_is_one_line_not_a_traceback(trained, capsys, tmp_path, content):
    data, _ = trained
    bad = tmp_path / "bad.npz"
    bad.write_bytes(content)
    assert main(["evaluate", "--model", str(bad), "--data", str(data)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bmpuppet: error: model") and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("flag", ["--filter-bone-weight", "--filter-noise", "--blend-runs"])
def test_a_negative_filter_or_blend_setting_is_one_line_before_any_training(trained, capsys, tmp_path, flag):
    data, _ = trained
    code = main(["train", "--data", str(data), "-o", str(tmp_path / "m.npz"), flag, "-1"])
    err = capsys.readouterr().err
    assert code == 2 and "must be >= 0" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.npz").exists()


def test_the_filter_bone_weight_given_is_the_one_trained_with(trained, tmp_path):
    from bmpuppet.network.model import load_model

    data, _ = trained
    assert train_tiny(data, tmp_path / "m.npz", "--filter-bone-weight", "2.5") == 1
    assert load_model(tmp_path / "m.npz").metadata["config"]["filter_bone_weight"] == 2.5


@pytest.mark.parametrize("options, field, value", [
    (["--hidden", "40"], "hidden", 40),
    (["--filter-hidden", "20"], "filter_hidden", 20),
    (["--goal", "0.005"], "goal", 0.005),
    (["--seed", "7"], "seed", 7),
    (["--threads", "2"], "threads", 2),
    (["--max-minutes", "0.5"], "max_seconds", 30.0),
    (["--max-epochs", "10"], "max_epochs", 10),
    (["--settle-weight", "3"], "settle_weight", 3.0),
    (["--no-reweigh"], "reweigh_switches", False),
    (["--filter-noise", "0.05"], "filter_noise", 0.05),
    (["--filter-bone-weight", "2.5"], "filter_bone_weight", 2.5),
    (["--blend-runs", "0"], "blend_runs", 0),
])
def test_each_option_of_train_sets_its_figure_and_no_other(options, field, value):
    from dataclasses import asdict

    from bmpuppet.cli import build_parser
    from bmpuppet.cli.network import train_config
    from bmpuppet.network.training.config import TrainConfig

    asked = asdict(train_config(build_parser().parse_args(["train", *options])))
    default = asdict(TrainConfig())
    assert asked[field] == value != default[field]
    del asked[field], default[field]
    assert asked == default


def test_jobs_below_one_is_one_line_before_any_training(trained, capsys, tmp_path):
    data, _ = trained
    assert main(["train", "--data", str(data), "-o", str(tmp_path / "m.npz"), "--jobs", "0"]) == 2
    err = capsys.readouterr().err
    assert "--jobs must be at least 1" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.npz").exists()
