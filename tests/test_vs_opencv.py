"""planarpose against OpenCV's SOLVEPNP_IPPE / SOLVEPNP_IPPE_SQUARE: the same two poses where
OpenCV is well defined (to rounding for squares and four points, to a small fraction of the
noise's effect for n >= 5, where the homographies are normalised differently), and correct answers
where OpenCV is not."""

from __future__ import annotations

import numpy as np
import pytest

import planarpose
from conftest import K, facing_pose, project_px, rodrigues, rot_err
from planarpose import PlanarPoseError

cv2 = pytest.importorskip("cv2", reason="OpenCV (opencv-python-headless) is not installed")


def SQUARE(s):
    return np.array([[-s / 2, s / 2, 0], [s / 2, s / 2, 0], [s / 2, -s / 2, 0], [-s / 2, -s / 2, 0]])


def opencv_poses(obj, img, flags):
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, None, flags=flags)
    poses = [(cv2.Rodrigues(r)[0], t.ravel()) for r, t in zip(rvecs, tvecs)]
    ok = n == 2 and all(np.isfinite(R).all() and np.isfinite(t).all() for R, t in poses)
    return poses if ok else None


def assert_same_pose_sets(ours, theirs, tol=1e-6):
    """Each OpenCV pose equals one of ours (OpenCV sorts by a float32 error, so the order of two
    near-equal candidates may differ)."""
    for R, t in theirs:
        errs = [max(rot_err(c.R, R), np.linalg.norm(c.t - t) / np.linalg.norm(t)) for c in ours]
        assert min(errs) < tol, f"OpenCV pose not among planarpose's: errors {errs}"


def pose_set_distance(ours, theirs):
    """The largest, over OpenCV's poses, distance to the nearest of ours (rotation angle in rad,
    or relative translation, whichever is larger)."""
    return max(min(max(rot_err(c.R, R), np.linalg.norm(c.t - t) / np.linalg.norm(t)) for c in ours) for R, t in theirs)


def test_generic_ippe_agrees_with_opencvs_isotropic_ho_to_a_fraction_of_the_noise(rng):
    """The same IPPE as OpenCV's, checked against the part of the estimate both must share.

    OpenCV's homography (Harker-O'Leary) normalises the model points isotropically, ours whitens
    them (unit variance along both principal axes), which keeps elongated targets exact (isotropic
    HO is wrong by up to 8e-6 at 1:10^4 and 2e-3 at 1:10^6; whitened HO is exact to 1e-9 there,
    crates/planarpose/tests/hostile.rs). With exactly four points both compute the homography
    through them, so the poses agree to rounding: measured at most 9e-11 over 1,100 problems.
    With n >= 5 and 1 px of noise the two normalisations are two consistent estimators that
    differ by a small fraction of the noise's effect on the pose: over 40,000 problems of this
    distribution the distance between the two pose sets, relative to the error of OpenCV's best
    pose, has a median of 1.7e-4 to 3.3e-4 and, for n >= 8, a maximum of 2.7e-2; for n >= 8 their mean
    rotation errors agree to 2e-5 (20,000 problems). At n = 5..7 the HO itself is unstable at this noise (the
    paper advises n >= 6), both are sometimes wrong by a radian and can then pick different
    poses, so only the median is held there. A different pose (a bug) has a ratio of order 1.
    """
    four, small, large = [], [], []  # (distance, OpenCV's error) per problem
    while len(four) + len(small) + len(large) < 1000:
        n = int(rng.integers(4, 40))
        R, t = facing_pose(rng, max_tilt_deg=70)
        obj = np.hstack([rng.uniform(-1, 1, (n, 2)), np.zeros((n, 1))])
        img = project_px(obj, R, t) + rng.normal(0, 1.0, (n, 2))
        theirs = opencv_poses(obj, img, cv2.SOLVEPNP_IPPE)
        if theirs is None:
            continue
        d = pose_set_distance(planarpose.solve(obj, img, K), theirs)
        e = min(max(rot_err(Rc, R), np.linalg.norm(tc - t) / np.linalg.norm(t)) for Rc, tc in theirs)
        (four if n == 4 else small if n < 8 else large).append((d, e))
    four, small, large = (np.array(x) for x in (four, small, large))
    assert four[:, 0].max() < 1e-9, f"four points: poses differ by {four[:, 0].max():.1e}"
    for name, x in (("n = 5..7", small), ("n >= 8", large)):
        ratio = np.median(x[:, 0] / x[:, 1])
        assert ratio < 1e-3, f"{name}: median distance / error {ratio:.1e}"
    worst = np.max(large[:, 0] / large[:, 1])
    assert worst < 0.1, f"n >= 8: a pose differs by {worst:.2f} of its error"


def test_square_ippe_agrees_with_opencv_on_1000_noisy_markers(rng):
    compared = 0
    while compared < 1000:
        s = rng.uniform(0.02, 0.3)
        R, t = facing_pose(rng, depth=(0.3, 3.0), max_tilt_deg=70)
        img = project_px(SQUARE(s), R, t) + rng.normal(0, 0.5, (4, 2))
        theirs = opencv_poses(SQUARE(s), img, cv2.SOLVEPNP_IPPE_SQUARE)
        if theirs is None:
            continue
        assert_same_pose_sets(planarpose.solve_square(img, s, K), theirs)
        compared += 1


def test_near_fronto_parallel_centred_markers_always_solve(rng):
    """OpenCV 5.1 returns NaN or raises for a few of these (7 in 8000 when measured); planarpose
    must solve every one, exactly for noise-free corners."""
    for _ in range(2000):
        R = rodrigues(rng.normal(0, 1e-7, 3))
        t = np.array([rng.normal(0, 1e-6), rng.normal(0, 1e-6), 0.5])
        for dtype in (np.float64, np.float32):
            img = project_px(SQUARE(0.05), R, t).astype(dtype)
            sol = planarpose.solve_square(img, 0.05, K)
            for c in sol:
                assert np.isfinite(c.R).all() and np.isfinite(c.t).all()
            tol = 1e-12 if dtype == np.float64 else 1e-3
            assert rot_err(sol.best.R, R) < tol


def test_planes_at_z_equal_c_give_the_true_pose_where_opencv_does_not():
    obj = SQUARE(1.0) + [0, 0, 0.5]
    obj = np.vstack([obj, [0.2, -0.1, 0.5]])
    R = rodrigues([0.2, 0.1, 0.0])
    t = np.array([0.1, 0.0, 5.0])
    img = project_px(obj, R, t)
    sol = planarpose.solve(obj, img, K)
    assert rot_err(sol.best.R, R) < 1e-9 and sol.best.rms < 1e-9
    theirs = opencv_poses(obj, img, cv2.SOLVEPNP_IPPE)
    if theirs is not None:  # report OpenCV's error (12.8 degrees in OpenCV 5.1), don't depend on it
        worst = min(rot_err(Rc, R) for Rc, _ in theirs)
        print(f"OpenCV IPPE on a z = 0.5 plane: best rotation error {np.degrees(worst):.3f} deg")


@pytest.mark.parametrize(
    "obj, img, match",
    [
        (
            np.c_[np.arange(5.0), np.arange(5.0), np.zeros(5)],
            np.random.default_rng(0).uniform(0, 100, (5, 2)),
            "collinear",
        ),
        (
            np.c_[np.random.default_rng(1).uniform(0, 1, (5, 2)), np.zeros(5)],
            np.tile([[100.0, 100.0]], (5, 1)),
            "degenerate",
        ),
    ],
)
def test_garbage_that_opencv_reports_as_success_is_an_error(obj, img, match):
    # OpenCV returns n = 2 with NaN poses for both (measured with OpenCV 5.1).
    with pytest.raises(PlanarPoseError, match=match):
        planarpose.solve(obj, img, K)
