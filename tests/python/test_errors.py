"""Bad input raises typed exceptions with clear messages; nothing crashes the interpreter."""

import pathlib

import numpy as np
import pytest

import coopgrasp as cg


def test_wrong_length():
    m = cg.Model.paper_arm()
    with pytest.raises(cg.DimensionError, match=r"q: expected length 6, got 5"):
        m.rnea(np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError):  # also a ValueError
        m.fk([0.0] * 7)


def test_nan():
    m = cg.Model.paper_arm()
    q = np.zeros(6)
    q[2] = np.nan
    with pytest.raises(cg.DimensionError, match=r"q\[2\] is not finite"):
        m.crba(q)


def test_bad_target():
    m = cg.Model.paper_arm()
    with pytest.raises(cg.DimensionError, match="4×4"):
        m.ik(np.eye(3), np.zeros(6))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(cg.ModelError, match="not a rotation matrix"):
        m.ik(bad, np.zeros(6))


def test_unreachable():
    m = cg.Model.paper_arm()
    T = m.fk(np.zeros(6))
    T[0, 3] += 10.0
    with pytest.raises(cg.UnreachableError, match="target unreachable: best configuration leaves"):
        m.ik(T, np.zeros(6))


def test_urdf_errors(tmp_path):
    with pytest.raises(cg.UrdfFileNotFoundError, match="cannot read URDF file"):
        cg.Model.from_urdf(tmp_path / "missing.urdf", "a", "b")
    with pytest.raises(FileNotFoundError):
        cg.Model.from_urdf(tmp_path / "missing.urdf", "a", "b")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(cg.UrdfError, match="no link named 'b' \\(the requested tip link\\)"):
        cg.Model.from_urdf(bad, "a", "b")


def test_hierarchy():
    for cls in [cg.ModelError, cg.DimensionError, cg.UrdfError, cg.UnreachableError]:
        assert issubclass(cls, cg.CoopgraspError)
        assert issubclass(cls, ValueError)


def test_finite_input_that_overflows_is_an_error_not_nan():
    """q = 1e300 on the paper arm's prismatic joint: the inertia overflows; CRBA used to return
    NaN silently (issue #15)."""
    m = cg.Model.paper_arm()
    with pytest.raises(cg.ModelError, match="crba: the result overflows"):
        m.crba(np.full(6, 1e300))
    for f in (m.fk, m.jacobian, m.gravity_torques):
        try:
            out = f(np.full(6, 1e300))
        except cg.ModelError:
            continue
        assert np.all(np.isfinite(out)), f


def test_rpy_of_a_non_rotation_is_an_error():
    for bad, why in [(np.full((3, 3), np.nan), "not finite"), (np.zeros((3, 3)), "exceeds")]:
        with pytest.raises(cg.ModelError, match=why):
            cg.Model.rpy_from_rotation(bad)
    np.testing.assert_array_equal(cg.Model.rpy_from_rotation(np.eye(3)), [0.0, 0.0, 0.0])


CORRUPT_READER = r"""
import sys, coopgrasp as cg
for path in sys.argv[1:]:
    try:
        run = cg.read_mcap(path)
        print("ok", run.complete, flush=True)
    except cg.LogError as e:
        assert str(e), path
        print("LogError", flush=True)
"""


def test_corrupt_logs_raise_log_errors_and_never_crash(tmp_path):
    """One flipped bit per copy of a log: in every byte of the first chunk's header (where a
    bad uncompressed size made the mcap crate abort the interpreter allocating 7e18 bytes) and
    at 300 random places. Each copy is read in one child process: it either reads (possibly
    a prefix) or raises cg.LogError with a message — never dies."""
    import subprocess
    import sys

    out = tmp_path / "run"
    cg_bin = pathlib.Path(__file__).resolve().parents[2] / "target" / "release" / "coopgrasp"
    r = subprocess.run([str(cg_bin), "run", "--duration", "3", "--out", str(out), "--reproducible"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    src = (out / "run.mcap").read_bytes()
    # The first chunk record, found by walking the top-level records (opcode, u64 length).
    at, chunk = 8, None
    while at + 9 <= len(src):
        length = int.from_bytes(src[at + 1 : at + 9], "little")
        if src[at] == 0x06:
            chunk = at
            break
        at += 9 + length
    assert chunk is not None
    rng = np.random.default_rng(7)
    flips = [(chunk + k, bit) for k in range(9 + 8 + 8 + 8 + 4 + 4 + 4 + 8) for bit in range(8)]
    flips += [(int(rng.integers(len(src))), int(rng.integers(8))) for _ in range(300)]
    paths = []
    for i, (pos, bit) in enumerate(flips):
        b = bytearray(src)
        b[pos] ^= 1 << bit
        p = tmp_path / f"{i}.mcap"
        p.write_bytes(b)
        paths.append(str(p))
    r = subprocess.run([sys.executable, "-c", CORRUPT_READER, *paths], capture_output=True, text=True, check=False, timeout=600)
    lines = r.stdout.splitlines()
    assert r.returncode == 0, (f"died on {paths[len(lines)]} (flip {flips[len(lines)]})", r.stderr[-2000:])
    assert len(lines) == len(flips)
    counts = {k: sum(1 for line in lines if line.startswith(k)) for k in ("ok", "LogError")}
    assert counts["LogError"] > 0 and counts["ok"] + counts["LogError"] == len(flips), counts


def test_arrays_must_hold_real_numbers():
    """NumPy's force-cast turned complex arrays into their real parts (a warning only), parsed
    strings and made None NaN; now each is a TypeError naming the argument (a PEP 678 note)."""
    m = cg.Model.paper_arm()
    positions = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0]])
    for bad, match in [
        (np.zeros(6, dtype=complex), "complex values are not accepted"),
        ([0, 0, 0, 0, 0, 1j], "complex values are not accepted"),
        (["0"] * 6, "expected real numbers, got an array of dtype <U1"),
        ([None] * 6, "expected real numbers, got an array of dtype object"),
    ]:
        with pytest.raises(TypeError, match=match) as info:
            m.fk(bad)
        assert "while processing 'q'" in getattr(info.value, "__notes__", []), info.value
    with pytest.raises(TypeError, match="complex values"):
        cg.distribute(positions.astype(complex), np.array([0, 0, 9.81, 0, 0, 0]), mu=0.5)
    with pytest.raises(TypeError, match="complex values"):
        m.rnea_batch(np.zeros((3, 6)), np.zeros((3, 6), dtype=complex), np.zeros((3, 6)))
    # What holds real numbers converts as before.
    reference = m.fk(np.zeros(6))
    for good in [np.zeros(6, dtype=np.float32), [0] * 6, np.zeros(6, dtype=np.int64), np.zeros(6, dtype=bool)]:
        assert np.array_equal(m.fk(good), reference)


def test_a_panic_is_an_internal_error_not_a_panic_exception():
    """Every Python-facing call runs inside a guard: a panic (a bug) reaches Python as
    cg.InternalError naming the call — catchable by `except Exception` — not as pyo3's
    PanicException (a BaseException)."""
    from coopgrasp._native import _panic_for_test

    with pytest.raises(cg.InternalError, match=r"_panic_for_test: internal error \(a bug in coopgrasp, please report it\): boom"):
        _panic_for_test("boom")
    try:
        _panic_for_test("caught")
    except Exception as e:  # noqa: BLE001 - the point: an ordinary Exception
        assert isinstance(e, cg.CoopgraspError)


def test_issue_15_leftovers_are_errors():
    """A rigid grasp's μ < 0 (unused, but a mistake) and a run shorter than one step (an empty
    run that ended with success) were accepted; the batch and the single call agree on f_min
    and on a huge μ."""
    positions = np.array([[0.15, 0, -0.1], [-0.075, 0.13, -0.1], [-0.075, -0.13, -0.1]])
    wrench = np.array([0, 0, 19.62, 0, 0, 0.0])
    with pytest.raises(cg.ModelError, match=r"mu must be non-negative and finite \(a rigid grasp does not use it\)"):
        cg.distribute(positions, wrench, mu=[-0.5] * 3, model="rigid")
    with pytest.raises(cg.CoopgraspError, match="shorter than one step, dt = 0.001 s"):
        cg.run(cg.Scenario.default(), duration=1e-4)
    for f_min in (-1.0, np.nan):
        with pytest.raises(cg.ModelError, match="f_min must be non-negative and finite"):
            cg.distribute(positions, wrench, mu=[0.5] * 3, f_min=f_min)
        with pytest.raises(cg.ModelError, match="f_min must be non-negative and finite"):
            cg.distribute_batch(positions, wrench[None], mu=[0.5] * 3, f_min=f_min)
    single = cg.distribute(positions, wrench, mu=[1e300] * 3).status
    assert cg.distribute_batch(positions, wrench[None], mu=[1e300] * 3)[0] == [single]
