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


def test_a_generated_campaign_of_bad_scenarios_never_crashes_hangs_or_fails_internally():
    """1,000 cases of `scripts/cli_campaign.py` (seed 1): shipped scenarios with one or two
    generated mutations through check, run, distribute and export. Every outcome is an exit 2
    with an `error:` line, or a read (0 or a physical 1); none is a crash, a hang, an internal
    error or an exit 2 without a message (docs/reliability.md: 5,000 cases of seed 2)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("cli_campaign", ROOT / "scripts" / "cli_campaign.py")
    campaign = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(campaign)
    report = campaign.campaign(1000, seed=1, workers=2, timeout=60)
    assert not report["failures"], [(f["mutation"], f["args"], f["exit"], f["stderr"][-300:]) for f in report["failures"]]
    assert set(report["by_outcome"]) == {"typed", "read"}
    # Both classes are exercised: the generator reaches valid scenarios as well as bad ones.
    assert report["by_outcome"]["read"] > 100 and report["by_outcome"]["typed"] > 700, report["by_outcome"]
