"""Pose covariances from Python (issue 10, part 2): the ``covariance=`` option of every solve,
the ROS layout, and a seeded Monte Carlo of the coverage of the 95 % ellipsoid through
``planarpose.solve(..., covariance=True)``.

Run as a script (``python tests/test_covariance.py [--trials N]``) it prints the README's
Python coverage table from the same configurations and generator the test uses.
"""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose
from planarpose import PlanarPoseError

#: 95 % quantile of chi-square with 6 degrees of freedom.
CHI2_6_95 = 12.591587243743977
DIST = np.array([-0.25, 0.08, 1e-3, -5e-4, 0.0])

#: name: (points (None: a 10 cm square marker), side, depth range, tilt range (deg), sigma px,
#: distortion, sigma estimated)
CONFIGS = {
    "square 10 cm, near (0.3-0.6 m), tilt 0-60°": (None, 0.1, (0.3, 0.6), (0, 60), 0.5, False, False),
    "square 10 cm, near, distortion": (None, 0.1, (0.3, 0.6), (0, 60), 0.5, True, False),
    "square 10 cm, far (1.5-2.5 m) and ambiguous (tilt < 20°)": (None, 0.1, (1.5, 2.5), (0, 20), 0.2, False, False),
    "board n = 10, 30 cm at 0.6-1.2 m": (10, 0.3, (0.6, 1.2), (0, 60), 1.0, False, False),
    "board n = 10, distortion": (10, 0.3, (0.6, 1.2), (0, 60), 1.0, True, False),
    "board n = 100, σ estimated": (100, 0.3, (0.6, 1.2), (0, 60), 1.0, False, True),
}
TRIALS = 2000


def true_pose(rng, depth, tilt):
    """A plane at a depth in ``depth`` on a ray within the image, tilted by an angle in ``tilt``
    (degrees) about a random in-plane axis, spun about its normal."""
    ray = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15), 1.0])
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, ray / np.linalg.norm(ray))
    align = planarpose.rodrigues(axis / np.linalg.norm(axis) * math.asin(min(1.0, np.linalg.norm(axis))))
    spin = planarpose.rodrigues([0, 0, rng.uniform(0, 2 * np.pi)])
    a = rng.uniform(0, 2 * np.pi)
    tilted = planarpose.rodrigues(np.array([np.cos(a), np.sin(a), 0]) * np.radians(rng.uniform(*tilt)))
    return align @ tilted @ spin, ray * rng.uniform(*depth)


def mahalanobis2(candidate, R, t):
    """(rvec, t) difference of the candidate from the truth in the metric of its covariance; the
    estimate's rotation vector is taken in the representation nearest the truth's (they may
    straddle |rvec| = pi)."""
    r_true = planarpose.rotation_to_rvec(R)
    r = candidate.rvec
    theta = np.linalg.norm(r)
    if theta > 0:
        r = min((r, r * (1 - 2 * np.pi / theta)), key=lambda v: np.linalg.norm(v - r_true))
    e = np.r_[r - r_true, candidate.t - t]
    return float(e @ np.linalg.solve(candidate.covariance, e))


def coverage(name, trials=TRIALS, seed=0):
    """Fractions of trials whose true pose lies inside the 95 % chi-square(6) ellipsoid of the
    candidate on the true branch: with ``refine=True`` (the ML pose) and ``refine=False`` (the
    IPPE pose), both through ``planarpose.solve(..., covariance=True)``."""
    n, side, depth, tilt, sigma, distortion, estimated = CONFIGS[name]
    camera = planarpose.Camera(K, DIST if distortion else None)
    rng = np.random.default_rng([seed, sum(map(ord, name))])
    inside = {True: 0, False: 0}
    for _ in range(trials):
        R, t = true_pose(rng, depth, tilt)
        if n is None:
            obj = planarpose.square_object_points(side)
        else:
            obj = np.c_[rng.uniform(-side / 2, side / 2, (n, 2)), np.zeros(n)]
        img = camera.project_points(obj, R, t) + rng.normal(0, sigma, (len(obj), 2))
        for refine in (True, False):
            sol = planarpose.solve(
                obj, img, camera, refine=refine, covariance=True, sigma_px=None if estimated else sigma
            )
            c = min(sol, key=lambda c: planarpose.rotation_angle(c.R, R))
            inside[refine] += mahalanobis2(c, R, t) <= CHI2_6_95
    return inside[True] / trials, inside[False] / trials


@pytest.mark.parametrize("name", list(CONFIGS))
def test_the_95_percent_ellipsoid_holds_the_true_pose_95_percent_of_the_time(name):
    """2000 seeded trials per configuration: with refinement (the ML pose) the true pose lies in
    the 95 % ellipsoid 95 +- 2 % of the time, for square markers near, distorted and far and
    ambiguous (the right branch), n = 10 boards, and an n = 100 board with sigma estimated. The
    same first-order covariance centred on the non-refined IPPE pose is not calibrated (85-90 %
    for boards and near squares, whose IPPE pose is less accurate than the ML one), as
    documented: it is farther from 95 % in every configuration."""
    ml, ippe = coverage(name)
    print(f"\n{name}: refine=True {100 * ml:.1f} %, refine=False {100 * ippe:.1f} %")
    assert 0.93 <= ml <= 0.97
    assert abs(ippe - 0.95) > abs(ml - 0.95)


def test_no_covariance_unless_asked():
    R, t = planarpose.rodrigues([0.3, -0.2, 0.1]), np.array([0.02, -0.01, 0.5])
    corners = planarpose.Camera(K).project_points(planarpose.square_object_points(0.1), R, t)
    s = planarpose.solve_square(corners, 0.1, K)
    assert s.best.covariance is None and "covariance" not in s.best.to_dict()
    assert planarpose.solve_square_batch(corners[None], 0.1, K).covariance is None
    with pytest.raises(PlanarPoseError, match="no covariance: solve with covariance=True"):
        s.best.covariance_ros()


def test_a_square_needs_sigma_and_a_board_estimates_it():
    rng = np.random.default_rng(1)
    R, t = facing_pose(rng, depth=(0.4, 0.6), max_tilt_deg=50.0)
    camera = planarpose.Camera(K)
    corners = camera.project_points(planarpose.square_object_points(0.1), R, t) + rng.normal(0, 0.3, (4, 2))
    for call in (
        lambda: planarpose.solve_square(corners, 0.1, camera, covariance=True),
        lambda: planarpose.solve_square_batch(corners[None], 0.1, camera, covariance=True),
        lambda: planarpose.solve(planarpose.square_object_points(0.1), corners, camera, covariance=True),
        lambda: planarpose.estimate("ippe", planarpose.square_object_points(0.1), corners, camera, covariance=True),
    ):
        with pytest.raises(PlanarPoseError, match=r"sigma_px is required: the residuals have 2 degrees of freedom"):
            call()
    # sigma scales the covariance by sigma^2, nothing else.
    a = planarpose.solve_square(corners, 0.1, camera, refine=True, covariance=True, sigma_px=0.5)
    b = planarpose.solve_square(corners, 0.1, camera, refine=True, covariance=True, sigma_px=1.0)
    assert np.allclose(b.best.covariance, 4 * a.best.covariance, rtol=1e-9, atol=0)
    # n = 10: sigma estimated from the residuals (2N - 6 = 14 degrees of freedom).
    obj = rng.uniform(-0.1, 0.1, (10, 2))
    img = camera.project_points(obj, R, t) + rng.normal(0, 0.5, (10, 2))
    est = planarpose.solve(obj, img, camera, refine=True, covariance=True)
    resid = planarpose.refine_pose(obj, img, camera, est.best.R, est.best.t)[1]["final_cost"]
    given = planarpose.solve(obj, img, camera, refine=True, covariance=True, sigma_px=1.0)
    sigma2_hat = resid / (2 * 10 - 6)
    # The branch term depends on sigma too; the best candidate here is unambiguous.
    assert np.allclose(est.best.covariance, sigma2_hat * given.best.covariance, rtol=1e-6)


def test_every_solve_gives_the_same_covariance_for_the_same_candidate():
    """solve_square, solve on the square's points, the batches and estimate("ippe") agree on the
    covariance of the same (refined) candidate; a batch item is its single solve bit for bit."""
    rng = np.random.default_rng(2)
    camera = planarpose.Camera(K, DIST)
    obj = planarpose.square_object_points(0.1)
    quads = []
    for _ in range(5):
        R, t = facing_pose(rng, depth=(0.4, 0.8), max_tilt_deg=60.0, fov=0.2)
        quads.append(camera.project_points(obj, R, t) + rng.normal(0, 0.5, (4, 2)))
    quads = np.stack(quads)
    kw = dict(refine=True, covariance=True, sigma_px=0.5)
    batch = planarpose.solve_square_batch(quads, 0.1, camera, **kw)
    pts = planarpose.solve_batch(obj, quads, camera, **kw)
    assert batch.covariance.shape == (5, 2, 6, 6) and batch.ok.all()
    for i, q in enumerate(quads):
        single = planarpose.solve_square(q, 0.1, camera, **kw)
        assert np.array_equal(batch.covariance[i, 0], single.best.covariance)
        assert np.array_equal(batch.solution(i)[1].covariance, single[1].covariance)
        general = planarpose.solve(obj, q, camera, **kw)
        assert np.array_equal(pts.covariance[i], np.stack([general[0].covariance, general[1].covariance]))
        # Both refined to the ML pose: the same candidate, the same covariance to rounding.
        assert np.allclose(general.best.covariance, single.best.covariance, rtol=1e-5, atol=1e-14)
    # estimate("ippe") returns solve's two candidates, so their covariances.
    R, t = facing_pose(rng, depth=(0.4, 0.8))
    board = rng.uniform(-0.1, 0.1, (12, 2))
    img = camera.project_points(board, R, t) + rng.normal(0, 0.5, (12, 2))
    est = planarpose.estimate("ippe", board, img, camera, covariance=True)
    sol = planarpose.solve(board, img, camera, covariance=True)
    assert np.allclose(est[0].covariance, sol[0].covariance, rtol=1e-9, atol=0)
    # A method with its own candidates gets a covariance for each.
    assert all(c.covariance is not None for c in planarpose.estimate("epnp", board, img, camera, covariance=True))


def test_a_failed_batch_item_has_nan_covariances_and_its_reason():
    camera = planarpose.Camera(K)
    obj = planarpose.square_object_points(0.1)
    good = camera.project_points(obj, planarpose.rodrigues([0.3, 0.1, 0]), [0, 0, 0.5])
    quads = np.stack([good, np.full((4, 2), np.nan)])
    b = planarpose.solve_square_batch(quads, 0.1, camera, covariance=True, sigma_px=0.5)
    assert b.ok.tolist() == [True, False] and np.isnan(b.covariance[1]).all()
    assert np.isfinite(b.covariance[0]).all() and "non-finite" in b.reasons[1]


def rpy(R):
    """Fixed-axis roll, pitch, yaw of R = Rz(yaw) Ry(pitch) Rx(roll) (the test's own oracle)."""
    return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(R[2, 0]), math.atan2(R[1, 0], R[0, 0])])


def test_ros_layout_position_quaternion_and_rpy_covariance():
    rng = np.random.default_rng(3)
    camera = planarpose.Camera(K)
    R, t = facing_pose(rng, depth=(0.4, 0.6), max_tilt_deg=50.0)
    obj = rng.uniform(-0.1, 0.1, (20, 2))
    img = camera.project_points(obj, R, t) + rng.normal(0, 0.5, (20, 2))
    c = planarpose.solve(obj, img, camera, refine=True, covariance=True, sigma_px=0.5).best
    ros = c.covariance_ros()
    assert set(ros) == {"position", "orientation", "rpy", "covariance"}
    assert np.array_equal(ros["position"], c.t)
    x, y, z, w = ros["orientation"]
    assert w >= 0 and abs(x * x + y * y + z * z + w * w - 1) < 1e-12
    Rq = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    assert np.abs(Rq - c.R).max() < 1e-12
    assert np.allclose(ros["rpy"], rpy(c.R), atol=1e-12)
    # (x, y, z, roll, pitch, yaw) = A (rvec, t) to first order: A's rotation block by central
    # differences of the angles in rvec.
    h = 1e-6
    J = np.column_stack(
        [
            (rpy(planarpose.rodrigues(c.rvec + h * e)) - rpy(planarpose.rodrigues(c.rvec - h * e))) / (2 * h)
            for e in np.eye(3)
        ]
    )
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = J
    expected = A @ c.covariance @ A.T
    assert ros["covariance"].shape == (6, 6)
    assert np.allclose(ros["covariance"], expected, rtol=1e-6, atol=1e-9 * np.abs(expected).max())


def main():
    ap = argparse.ArgumentParser(description="The README's Python coverage table")
    ap.add_argument("--trials", type=int, default=TRIALS)
    args = ap.parse_args()
    print("| configuration | σ (px) | `solve(..., refine=True, covariance=True)` | `refine=False` (IPPE pose) |")
    print("|---|---|---|---|")
    for name, cfg in CONFIGS.items():
        ml, ippe = coverage(name, args.trials)
        sigma = f"{cfg[4]:g}" + (" (estimated)" if cfg[6] else "")
        print(f"| {name} | {sigma} | {100 * ml:.1f} % | {100 * ippe:.1f} % |")


if __name__ == "__main__":
    main()
