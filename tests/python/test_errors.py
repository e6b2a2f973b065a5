"""Bad input raises typed exceptions with clear messages; nothing crashes the interpreter."""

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
