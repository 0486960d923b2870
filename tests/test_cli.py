"""The command line: files it writes, and one-line errors for bad input."""

import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from cybhand_drake import __version__
from cybhand_drake.cli import EXIT_FAILED_RUN, EXIT_USAGE, _parser, main
from cybhand_drake.config import load_scenario
from cybhand_drake.network import load_checkpoint


def _fails(capsys, argv, *needles):
    """Run the CLI, expect the usage exit code and a single 'cybhand: error:' line."""
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert err.startswith("cybhand: error:"), err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err


def _exits_cleanly(capsys, argv) -> str:
    """Run the CLI on an option argparse answers itself (--help, --version): exit status 0, its stdout."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 0
    return capsys.readouterr().out


def test_version_prints_the_package_version(capsys):
    assert _exits_cleanly(capsys, ["--version"]) == f"cybhand {__version__}\n"


def test_help_says_what_the_tool_is_lists_the_commands_and_gives_examples(capsys):
    text = _exits_cleanly(capsys, ["--help"])
    assert "The CYBHAND neural multi-finger hand controller, simulated in Drake." in text
    assert "thin layer" not in text and "``" not in text
    for example in ("cybhand simulate ", "cybhand simulate --scenario realistic", "cybhand reproduce --out results"):
        assert f"\n  {example}" in text, example
    assert "exit status: 0 done; 2 bad input" in text
    subcommands = next(action for action in _parser()._actions if action.choices)
    assert list(subcommands.choices) == ["simulate", "scenarios", "hands", "grasp", "linearize", "sweep", "sweep-report", "generate-data",
                                         "train", "collect", "calibrate", "reproduce"]  # fmt: skip
    for name, command in subcommands.choices.items():
        assert command.description and "\n" not in command.description, name
        assert name in text


@pytest.fixture
def malformed_sdf(tmp_path):
    path = tmp_path / "broken.sdf"
    path.write_text("<?xml version='1.0'?><sdf version='1.9'><model name='broken'><link name='object'>")
    return path


@pytest.mark.parametrize(
    "extra, needles",
    [
        (["--object", "teapot"], ["unknown object 'teapot'", "sphere"]),
        (["--object", "/nonexistent/obj.sdf"], ["not found", "/nonexistent/obj.sdf"]),
        (["--kp", "nan"], ["gains.kp", "finite"]),
        (["--kd", "-5"], ["gains.kd", "negative"]),
        (["--ki", "1,2,3"], ["gains.ki", "6 values"]),
        (["--period", "0"], ["trajectory.period", "positive"]),
        (["--time-step", "0.1"], ["plant.time_step"]),
        (["--amplitude", "0", "0.05", "0", "0", "0", "0"], ["trajectory unreachable", "finger"]),
        (["--config", "/nonexistent/scenario.yaml"], ["config file not found"]),
        (["--seed", "-1"], ["seed must be in [0, 4294967295], got -1"]),
    ],
)
def test_bad_input_is_one_line(capsys, tmp_path, extra, needles):
    _fails(capsys, ["simulate", "--quiet", "--out", str(tmp_path / "out"), *extra], *needles)


def test_malformed_model_file_is_one_line(capsys, tmp_path, malformed_sdf):
    _fails(capsys, ["simulate", "--quiet", "--out", str(tmp_path), "--object", str(malformed_sdf)], "cannot load")


@pytest.mark.parametrize(
    "text, needle",
    [("plant: [1, 2", "not valid YAML"), ("gains:\n  kq: 3\n", "unknown key(s) ['kq']"), ("speed: 3\n", "unknown scenario key")],
)
def test_malformed_config_is_one_line(capsys, tmp_path, text, needle):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    _fails(capsys, ["simulate", "--quiet", "--config", str(path), "--out", str(tmp_path)], needle)


def test_dropping_gains_exit_nonzero_and_keep_the_logs(capsys, tmp_path):
    out = tmp_path / "drop"
    code = main(["simulate", "--quiet", "--kp", "1e6", "--kd", "0", "--ki", "0", "--duration", "2", "--out", str(out)])
    assert code == EXIT_FAILED_RUN
    assert "object_dropped" in capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "object_dropped"
    logs = pd.read_csv(out / "logs.csv")
    assert 0 < logs["t [s]"].iloc[-1] < 2.0


@pytest.mark.slow
def test_simulate_writes_logs_config_and_metrics(tmp_path):
    """The installed console script, end to end, on a short run."""
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "cybhand_drake.cli", "simulate", "--quiet", "--duration", "0.3", "--settle", "0.1", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    required = {
        "status", "rms_position_error_m", "max_position_error_m", "rms_orientation_error_rad",
        "min_active_contacts", "max_friction_ratio", "settle_s", "sim_time_s", "wall_time_s", "real_time_factor",
    }  # fmt: skip
    assert required <= set(metrics) and metrics["status"] == "ok"
    assert json.loads(proc.stdout) == metrics
    csv = pd.read_csv(out / "logs.csv")
    parquet = pd.read_parquet(out / "logs.parquet")
    assert list(csv.columns) == list(parquet.columns)
    assert all(col.endswith("]") and " [" in col for col in csv.columns)
    assert {"t [s]", "p_WO_y [m]", "tau_finger_1_abduction [N*m]", "f_finger_3_normal [N]"} <= set(csv.columns)
    pd.testing.assert_frame_equal(csv, parquet, check_exact=False, rtol=1e-12)
    assert len(csv) == 61  # 0.3 s logged every 5 ms
    config = (out / "config.yaml").read_text()
    assert "amplitude" in config and "seed" in config
    env = json.loads((out / "environment.json").read_text())
    assert env["packages"]["drake"] and "seed" in env


def test_a_run_no_longer_than_its_settle_time_is_refused_and_writes_nothing(capsys, tmp_path):
    """Refused before it starts: the error is the one line on stderr, progress or not."""
    out = tmp_path / "run"
    err = _fails(capsys, ["simulate", "--duration", "0.2", "--out", str(out)])
    assert err == ("cybhand: error: the run (0.2 s) is not longer than settle_s (0.5 s): no error figure could be computed; "
                   "give a duration > settle_s (--duration) or a shorter simulation.settle_s (--settle)")
    assert not out.exists()


def test_seed_is_the_scenarios_and_recorded_with_the_run(tmp_path):
    out = tmp_path / "run"
    assert main(["simulate", "--quiet", "--seed", "5", "--duration", "0.2", "--settle", "0.1", "--out", str(out)]) == 0
    assert load_scenario(out / "config.yaml").seed == 5
    assert json.loads((out / "environment.json").read_text())["seed"] == 5


def test_progress_in_a_log_file_is_whole_lines(tmp_path):
    """stderr to a file, not a terminal: no carriage return, every line whole, the last one the run's end."""
    log = tmp_path / "stderr.log"
    argv = [sys.executable, "-m", "cybhand_drake.cli", "simulate", "--duration", "0.3", "--settle", "0.1", "--out", str(tmp_path / "run")]
    with log.open("w") as stderr:
        assert subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=stderr, timeout=300).returncode == 0
    text = log.read_text()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert all(re.fullmatch(r"simulating +\d\.\d\d / 0\.30 s", line) for line in lines), lines
    assert 2 <= len(lines) <= 12 and lines[-1] == "simulating   0.30 / 0.30 s"


def test_neural_controller_writes_the_same_metrics_as_the_analytic_one(tmp_path):
    keys = {}
    for controller in ("analytic", "neural"):
        out = tmp_path / controller
        assert main(["simulate", "--quiet", "--controller", controller, "--duration", "0.2", "--settle", "0.1", "--out", str(out)]) == 0
        keys[controller] = set(json.loads((out / "metrics.json").read_text()))
    assert keys["neural"] == keys["analytic"]


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("network.npz", None, "network checkpoint not found: {}"),
        ("notes.txt", b"weights: see the lab book\n", "{} is not a network checkpoint (not an npz archive)"),
        ("empty.npz", b"", "{} is not a network checkpoint (not an npz archive)"),
        ("noise.npz", bytes(range(256)) * 4, "{} is not a network checkpoint (not an npz archive)"),
        ("cut.npz", b"PK\x03\x04 then nothing of a zip", "{} is not a readable network checkpoint (BadZipFile: File is not a zip file)"),
    ],
    ids=["missing", "text", "empty", "random_bytes", "cut_zip"],
)
def test_bad_checkpoint_is_one_line(capsys, tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    argv = ["simulate", "--quiet", "--controller", "neural", "--checkpoint", str(path), "--out", str(tmp_path / "o")]
    assert _fails(capsys, argv) == "cybhand: error: " + message.format(path)
    assert not (tmp_path / "o").exists()


def test_training_on_an_empty_or_missing_pattern_file_is_one_line(capsys, tmp_path):
    from cybhand_drake.learning.patterns import ARRAYS, PatternSet

    empty = PatternSet({k: np.zeros((0, 12 if c == "n" else c) if c else 0) for k, (c, _) in ARRAYS.items()}).save(tmp_path / "empty.npz")
    _fails(capsys, ["train", "--quiet", "--data", str(empty), "--test-data", str(empty), "--out", str(tmp_path)], "holds no patterns")
    _fails(capsys, ["train", "--quiet", "--data", str(tmp_path / "none.npz"), "--out", str(tmp_path)], "pattern file not found")
    _fails(capsys, ["generate-data", "--quiet", "--trajectories", "0", "--configurations", "0"], "patterns need")
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    _fails(capsys, ["generate-data", "--quiet", "--out", str(blocked / "patterns.npz")], "cannot write", str(blocked))


@pytest.mark.slow
def test_generate_data_and_train_write_their_files(capsys, tmp_path):
    data = tmp_path / "patterns.npz"
    argv = ["--quiet", "--trajectories", "2", "--configurations", "30", "--periods", "2", "2.5", "--workers", "1"]
    assert main(["generate-data", *argv, "--out", str(data)]) == 0
    assert json.loads(capsys.readouterr().out)["patterns"] == len(np.load(data)["dtheta"])
    out = tmp_path / "train"
    argv = ["train", "--quiet", "--data", str(data), "--test-data", str(data), "--epochs", "3", "--figures"]
    assert main([*argv, "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["epochs_run"] == 3 and summary == json.loads((out / "evaluation.json").read_text())
    assert len(pd.read_csv(out / "history.csv")) == 4  # epoch 0 (untrained) and 3 epochs
    assert all((out / name).stat().st_size > 10_000 for name in ("fig3a_patterns.png", "fig3b_error_histogram.png", "fig3cd_predictions.png"))
    network = load_checkpoint(out / "network.npz")
    assert network.metadata["held_out"] == summary["held_out"] and network.metadata["epochs_run"] == 3


def test_out_of_range_inputs_warn_in_one_line(capsys, tmp_path):
    argv = ["simulate", "--quiet", "--controller", "neural", "--amplitude", "0", "0", "0.03", "0", "0", "0"]
    assert main([*argv, "--period", "4", "--duration", "1", "--out", str(tmp_path)]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith("cybhand: warning: at t = ")
    assert "outside its training range" in warnings[0]
