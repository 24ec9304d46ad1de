"""plane_tolerance and Solution.plane_deviation from Python: every function that takes (N, 3)
object points accepts the tolerance, reports the measured deviation (batch rows too), and
refuses points beyond it with an error that names both numbers."""

from __future__ import annotations

import re

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose, project_px, rodrigues
from planarpose import PlanarPoseError


def bent_board(d: float, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Nine points of a 2 x 2 board, corners lifted by d·x·y off its plane, moved rigidly.

    The lift sums to zero and is uncorrelated with x and y, so the fitted plane stays z = 0:
    the largest distance to it is d (the corners) and the RMS in-plane spread is sqrt(4/3)
    (4 corners at sqrt 2, 4 edge midpoints at 1, the centre at 0), so the deviation is exactly
    d / sqrt(4/3), whatever the rigid motion."""
    g = np.array([(x, y) for x in (-1.0, 0.0, 1.0) for y in (-1.0, 0.0, 1.0)])
    flat = np.c_[g, d * g[:, 0] * g[:, 1]]
    R = rodrigues(rng.normal(size=3))
    return flat @ R.T + rng.normal(size=3), d / np.sqrt(4.0 / 3.0)


def numbers(message: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+\.\d+e-?\d+", message)]


def scene(rng, obj):
    """Pixels of obj under a pose facing the camera (the object's own frame is arbitrary, so
    the pose is taken relative to its centroid)."""
    R, t = facing_pose(rng)
    return project_px(obj - obj.mean(axis=0), R, t)


def test_within_tolerance_reports_the_deviation(rng):
    obj, want = bent_board(1e-4, rng)
    img = scene(rng, obj)
    s = planarpose.solve(obj, img, K)
    assert s.plane_deviation == pytest.approx(want, rel=1e-9)
    assert s.to_dict()["plane_deviation"] == s.plane_deviation
    q = np.c_[img, np.ones(len(img))] @ np.linalg.inv(K).T
    assert planarpose.solve_normalized(obj, q[:, :2]).plane_deviation == pytest.approx(want, rel=1e-9)
    assert planarpose.solve(obj, img, K, refine=True).plane_deviation == pytest.approx(want, rel=1e-9)
    # Points given on z = 0 deviate by nothing.
    assert planarpose.solve(obj[:, :2], img, K).plane_deviation == 0.0


def test_batch_rows_keep_their_deviation(rng):
    obj, want = bent_board(2e-4, rng)
    bad, _ = bent_board(1e-1, rng)
    objs = np.stack([obj, obj, bad])
    imgs = np.stack([scene(rng, obj), scene(rng, obj), scene(rng, bad)])
    b = planarpose.solve_batch(objs, imgs, K)
    assert list(b.ok) == [True, True, False]
    assert b.plane_deviation[:2] == pytest.approx([want, want], rel=1e-9)
    assert np.isnan(b.plane_deviation[2])
    assert b.solution(1).plane_deviation == b.plane_deviation[1]
    assert "not coplanar" in b.reasons[2]
    # A looser tolerance accepts the third item and reports its deviation.
    loose = planarpose.solve_batch(objs, imgs, K, plane_tolerance=0.1)
    assert loose.ok.all()
    assert loose.plane_deviation[2] == pytest.approx(1e-1 / np.sqrt(4.0 / 3.0), rel=1e-9)


def test_beyond_tolerance_the_error_names_the_deviation_and_the_tolerance(rng):
    obj, dev = bent_board(1e-4, rng)
    img = scene(rng, obj)
    tol = 5e-5  # below dev = 8.66e-5, and printed exactly (the message gives 2 digits)
    calls = [
        lambda: planarpose.solve(obj, img, K, plane_tolerance=tol),
        lambda: planarpose.estimate("ippe", obj, img, K, plane_tolerance=tol),
        lambda: planarpose.estimate("epnp", obj, img, K, plane_tolerance=tol),
        lambda: planarpose.solve_ransac(obj, img, K, plane_tolerance=tol),
        lambda: planarpose.refine_pose(obj, img, K, np.eye(3), [0, 0, 5.0], plane_tolerance=tol),
    ]
    for call in calls:
        with pytest.raises(PlanarPoseError, match="not coplanar") as e:
            call()
        got = numbers(str(e.value))
        assert got == pytest.approx([dev, tol], rel=1e-3), str(e.value)
    # The default (1e-3) accepts it; a deviation of 8.7e-3 needs a looser tolerance.
    assert len(planarpose.estimate("ippe", obj, img, K)) == 2
    far, dev_far = bent_board(1e-2, rng)
    img_far = scene(rng, far)
    with pytest.raises(PlanarPoseError, match=r"not coplanar.*tolerance 1\.0e-3"):
        planarpose.solve(far, img_far, K)
    s = planarpose.solve(far, img_far, K, plane_tolerance=1e-2)
    assert s.plane_deviation == pytest.approx(dev_far, rel=1e-9)
    assert planarpose.solve_ransac(far, img_far, K, plane_tolerance=1e-2).solution.plane_deviation == pytest.approx(
        dev_far, rel=1e-9
    )


@pytest.mark.parametrize("tol", [-1e-3, float("nan"), "0.1", None])
def test_bad_tolerances_are_refused(tol):
    obj = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    img = project_px(obj - 0.5, np.eye(3), np.array([0, 0, 5.0]))
    with pytest.raises(PlanarPoseError, match="plane_tolerance"):
        planarpose.solve(obj, img, K, plane_tolerance=tol)
