"""Bounded work: a run's memory does not grow with its duration (the CLI streams its CSV
series and keeps no samples), and a long run shows where it is, also off a terminal."""

import pathlib
import subprocess
import sys

import pytest

import coopgrasp as cg

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "coopgrasp"

# The child's own peak resident set, measured by a fresh Python parent (ru_maxrss of its only
# child), so that no earlier process of the test session counts.
PEAK = (
    "import resource, subprocess, sys\n"
    "subprocess.run(sys.argv[1:], check=True, capture_output=True)\n"
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def peak_kib(*args):
    out = subprocess.run([sys.executable, "-c", PEAK, str(BIN), *map(str, args)], capture_output=True, text=True, check=True, timeout=300)
    return int(out.stdout)


@pytest.mark.parametrize("plant, short, long", [("model", 5, 60), ("rapier", 5, 40)])
def test_peak_memory_does_not_grow_with_the_duration(tmp_path, plant, short, long):
    # docs/reliability.md: 600 s of the default scenario peak at 10.8 MB against 10.6 MB for 10 s
    # (before: 2.04 GB against 47 MB). Here 8-12x longer runs, within 10 %.
    a = peak_kib("run", "--plant", plant, "--duration", short, "--out", tmp_path / "a")
    b = peak_kib("run", "--plant", plant, "--duration", long, "--out", tmp_path / "b")
    assert b <= 1.10 * a, f"{plant}: {long} s peaked at {b} KiB, {short} s at {a} KiB"
    # The streamed CSV series hold every step.
    rows = sum(1 for _ in open(tmp_path / "b" / "object.csv")) - 1
    assert rows == round(long / 1e-3)


def test_cli_progress_off_a_terminal_is_a_line_per_tenth(tmp_path):
    r = subprocess.run([str(BIN), "run", "--duration", "1", "--out", tmp_path], capture_output=True, text=True, check=True, timeout=120)
    lines = [x for x in r.stderr.splitlines() if x.startswith("progress:")]
    assert [x.split()[1] for x in lines] == [str(10 * k) for k in range(1, 11)], r.stderr
    assert "(1.000 of 1.000 s simulated" in lines[-1]


def test_python_run_progress_writes_to_sys_stderr(capsys):
    cg.run(cg.Scenario.default(), duration=0.5, progress=True)
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("coopgrasp.run:")]
    assert [x.split()[1] for x in lines] == [str(10 * k) for k in range(1, 11)], lines
    assert "(500 of 500 steps" in lines[-1]
    cg.run(cg.Scenario.default(), duration=0.05)
    assert "coopgrasp.run" not in capsys.readouterr().err


def test_the_summary_says_where_the_wall_time_goes(tmp_path):
    """The end-to-end real-time factor comes with the shares of the wall time spent in the
    ticks, the plant's steps and handing samples to the output thread, and that thread's busy
    time (it runs beside the loop); all 0 in a reproducible run."""
    run = cg.run(cg.Scenario.default(), duration=1.0, mcap=tmp_path / "run.mcap")
    s = run.summary
    shares = (s.tick_share, s.plant_share, s.output_share)
    assert all(0.0 < x < 1.0 for x in shares) and sum(shares) <= 1.0, shares
    assert 0.0 < s.writer_busy_share <= 1.0, s.writer_busy_share
    assert s.plant_share > s.tick_share  # the closed-chain RK4 step costs more than a tick
    assert cg.read_mcap(tmp_path / "run.mcap").summary == s
    quiet = cg.run(cg.Scenario.default(), duration=0.2, reproducible=True).summary
    assert (quiet.tick_share, quiet.plant_share, quiet.output_share, quiet.writer_busy_share) == (0.0, 0.0, 0.0, 0.0)
