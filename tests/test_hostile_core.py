"""Hostile inputs to the core through the existing Python API (issue 8 items 1-5): a confident
answer must be a correct one, and anything ill-posed or non-finite a PlanarPoseError."""

import numpy as np
import pytest

import planarpose
from conftest import project_px, rodrigues, rot_err
from planarpose import PlanarPoseError

ISSUE_K = np.array([[422.57, 0.0, 300.22], [0.0, 450.51, 402.78], [0.0, 0.0, 1.0]])
ISSUE_OBJ = np.array(
    [[12.5, 0.076, 0], [-17.44, -0.056, 0], [1.62, 0.043, 0], [-6, -0.1, 0], [-5.89, -0.103, 0]], float
)


@pytest.mark.parametrize("homography", ["ho", "dlt", "mlgn", "stgn"])
def test_issue_elongated_target_is_exact(homography):
    R, t = rodrigues([0.6, 1.0, -0.2]), np.array([0.39, 13.22, 210.27])
    s = planarpose.solve(ISSUE_OBJ, project_px(ISSUE_OBJ, R, t, ISSUE_K), ISSUE_K, homography=homography)
    assert rot_err(s.best.R, R) < 1e-9
    assert np.linalg.norm(s.best.t - t) / np.linalg.norm(t) < 1e-9
    assert s.best.rms < 1e-9


@pytest.mark.parametrize("off", [1e-3, 1e-1])
def test_nine_collinear_plus_one_is_refused(off):
    obj = np.array([[i, 0.0, 0.0] for i in range(9)] + [[4.0, 8 * off, 0.0]])
    R, t = rodrigues([0.4, -0.3, 0.2]), np.array([0.1, -0.2, 30.0])
    with pytest.raises(PlanarPoseError, match="fewer than 4 points in general position"):
        planarpose.solve(obj, project_px(obj, R, t, ISSUE_K), ISSUE_K)


@pytest.mark.parametrize("n", [4, 10])
def test_three_distinct_points_are_refused_not_called_collinear(n):
    three = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, 0.8, 0.0]])
    obj = three[np.arange(n) % 3]
    R, t = rodrigues([0.4, -0.3, 0.2]), np.array([0.1, -0.2, 6.0])
    with pytest.raises(PlanarPoseError, match="general position") as e:
        planarpose.solve(obj, project_px(obj, R, t, ISSUE_K), ISSUE_K)
    assert "are collinear:" not in str(e.value)


def test_three_nearly_collinear_of_four_is_exact_or_refused_monotonically():
    R, t = rodrigues([0.4, -0.3, 0.2]), np.array([0.1, -0.2, 6.0])
    refused = False
    for k in range(1, 15):
        d = 10.0**-k
        obj = np.array([[0, 0, 0], [1, d, 0], [2, 0, 0], [1, 1, 0]], float)
        try:
            s = planarpose.solve(obj, project_px(obj, R, t, ISSUE_K), ISSUE_K)
        except PlanarPoseError:
            refused = True
            continue
        assert not refused, f"refused at a larger offset but solved at {d:g}"
        err = min(rot_err(c.R, R) for c in s)
        assert err < 1e-9, (d, err)
    assert refused


def test_coplanar_elongated_tilted_plane_is_accepted_with_its_deviation():
    rng = np.random.default_rng(8)
    refused = 0
    for _ in range(200):
        F = rodrigues(rng.normal(size=3))
        plane = np.c_[rng.uniform(-0.5, 0.5, 12), rng.uniform(-0.5, 0.5, 12) * 1e-4, np.zeros(12)]
        obj = plane @ F.T + rng.normal(size=3)
        R, t = rodrigues([0.4, -0.3, 0.2]) @ F.T, np.array([0.0, 0.0, 4.0])
        t = t - R @ obj.mean(0)
        try:
            planarpose.solve(obj, project_px(obj, R, t, ISSUE_K), ISSUE_K)
        except PlanarPoseError as e:
            refused += "coplanar" in str(e)
    assert refused == 0


def test_non_coplanar_points_name_both_numbers():
    g = np.array([[x, y, 0.0] for x in range(5) for y in range(4)]) * 0.05
    g[7, 2] = 0.01
    R, t = rodrigues([0.4, -0.3, 0.2]), np.array([0.0, 0.0, 2.0])
    with pytest.raises(PlanarPoseError, match=r"not coplanar.*tolerance 1\.0e-3"):
        planarpose.solve(g, project_px(g, R, t, ISSUE_K), ISSUE_K)


def test_overflowing_coordinates_are_an_error_never_inf():
    obj = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 1e155]], float)
    img = np.array([[0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.1, 0.2], [0.15, 0.3]])
    for name in ("ippe_weak_perspective", "ippe_paraperspective", "ippe"):
        try:
            cands = planarpose.estimate(name, obj, img)
        except PlanarPoseError:
            continue
        assert all(np.isfinite(c.rms) for c in cands)


def test_subnormal_side_is_an_invalid_side():
    c = np.array([[-0.1, 0.1], [0.1, 0.1], [0.1, -0.1], [-0.1, -0.1]])
    with pytest.raises(PlanarPoseError, match="side_length") as e:
        planarpose.solve_square_normalized(c, 1e-320)
    assert "collinear" not in str(e.value)
