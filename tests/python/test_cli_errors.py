"""The CLI's exit codes keep their meaning on bad input: 2 with an `error:` line naming what
is wrong — never a panic (101), an abort, an "internal error" (3) or a hang."""

import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "coopgrasp"
DEFAULT = (ROOT / "scenarios" / "paper_three_supports.toml").read_text()


def cli(*args, timeout=60):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True, timeout=timeout, check=False)


def scenario(tmp_path, old, new):
    assert old in DEFAULT, old
    p = tmp_path / "s.toml"
    p.write_text(DEFAULT.replace(old, new, 1))
    return p


@pytest.mark.parametrize(
    "args, message",
    [
        (["distribute", "--time", "nan"], "--time: expected a non-negative number of seconds, got NaN"),
        (["distribute", "--time", "inf"], "--time: expected a non-negative number of seconds, got inf"),
        # Was exit 3, "internal error", with 300 digits of time.
        (["distribute", "--time", "1e308"], "--time 1e308 s is beyond the scenario's duration, 10.0 s"),
        (["run", "--duration", "0"], "--duration: expected a positive number of seconds, got 0"),
        (["run", "--duration", "nan"], "--duration: expected a positive number of seconds, got NaN"),
        (["check", "no/such/file.toml"], "no/such/file.toml"),
        (["export", "urdf", "--robot", "nobody"], "nobody"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(args, message):
    r = cli(*args)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert message in r.stderr and "panicked" not in r.stderr, r.stderr


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("dt = 0.001", "dt = 1e-300", "dt = 1e-300 s is below the smallest supported step, 1e-6 s"),
        ("dt = 0.001", "dt = 1e-12", "dt = 1e-12 s is below the smallest supported step"),
        ("duration = 10.0", "duration = 1e9", "more than the 1e8 a run may take"),
        ("duration = 10.0", "duration = 0.0001", "dt = 0.001 s is longer than the duration 0.0001 s"),
        ("mass = 2.0", "mass = -1.0", ":17:8: expected a number > 0, got -1"),
        ("mass = 2.0", "mass = nan", ":17:8: expected a number > 0, got NaN"),
    ],
)
def test_bad_scenarios_exit_2_naming_the_line(tmp_path, old, new, message):
    path = scenario(tmp_path, old, new)
    for command in (["check", path], ["run", path, "--out", tmp_path / "out"]):
        r = cli(*command)
        assert r.returncode == 2, (command, r.returncode, r.stderr)
        assert message in r.stderr and f"{path}:" in r.stderr and "panicked" not in r.stderr, r.stderr
