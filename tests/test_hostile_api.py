"""Hostile inputs at the Python boundary: garbage of every kind fed to every public function.

The contract (issue 8, items 6 and 13): a call either returns a result with no non-finite value
in it (an RMS of +inf is allowed only for a candidate flagged ``in_front=False``, and a batch's
failed items are NaN with ``ok`` False), or raises ``PlanarPoseError`` (a ValueError) whose
message names the bad argument. Never TypeError, OverflowError or any other exception, never a
crash. (Misspelt keyword names stay Python's TypeError, as for any function.) Hypothesis runs
derandomised, so a failure replays.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

import planarpose
from conftest import K, facing_pose, project_px
from planarpose import PlanarPoseError

SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))


class Exploding:
    """An object whose conversions raise."""

    def __array__(self, *a, **k):
        raise RuntimeError("boom")

    def __float__(self):
        raise RuntimeError("boom")

    def __index__(self):
        raise RuntimeError("boom")

    def __iter__(self):
        raise RuntimeError("boom")


SCALARS = st.sampled_from(
    [None, True, False, 0, 1, -1, 2**64, -(2**70), 0.5, -0.0, 1e-320, 1e308, np.nan, np.inf, -np.inf]
    + ["", "ho", "nope", b"bytes", 1j, object(), Exploding(), {}, {"a": 1}, [], (), [[]], [1, [2, 3]]]
    + [np.float32(1.5), np.int64(-3), np.uint64(2**63), np.bool_(True), np.array(np.nan), np.array([])]
    + [planarpose.Camera(K), planarpose.SOLVEPNP_IPPE, slice(1), range(3)]
)
ARRAYS = arrays(
    st.sampled_from([np.float64, np.float32, np.int32, np.uint8, np.bool_, np.complex128, np.float16]),
    array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=6),
) | arrays(
    np.float64,
    array_shapes(min_dims=1, max_dims=3, min_side=0, max_side=6),
    elements=st.floats(allow_nan=True, allow_infinity=True, width=64) | st.floats(-1e3, 1e3),
)
GARBAGE = SCALARS | ARRAYS | st.builds(lambda n: np.array(["a"] * n), st.integers(0, 4))


def _scene():
    rng = np.random.default_rng(8)
    R, t = facing_pose(rng)
    obj = np.hstack([rng.uniform(-1, 1, (8, 2)), np.zeros((8, 1))])
    img = project_px(obj, R, t)
    corners = project_px(planarpose.square_object_points(0.5), R, t)
    q = (img - K[:2, 2]) / 800.0
    return R, t, obj, img, corners, q


R0, T0, OBJ, IMG, CORNERS, Q = _scene()
CAMERA = planarpose.Camera(K, [-0.1, 0.01, 0, 0, 0])
COV = planarpose.solve_square(CORNERS, 0.5, K, refine=True, covariance=True, sigma_px=0.5).best.covariance
FILTER = planarpose.PoseFilter()

#: Every public function with a set of good arguments (by name); one at a time is replaced.
CALLS = {
    "solve": (
        planarpose.solve,
        dict(
            object_points=OBJ,
            image_points=IMG,
            camera_matrix=K,
            dist_coeffs=None,
            homography="dlt",
            u0=[0.1, 0.1],
            refine=False,
            covariance=True,
            sigma_px=0.5,
        ),
    ),
    "solve_normalized": (
        planarpose.solve_normalized,
        dict(object_points=OBJ, normalized_points=Q, homography="ho", u0=None, refine=True),
    ),
    "solve_square": (
        planarpose.solve_square,
        dict(
            corners=CORNERS,
            side_length=0.5,
            camera_matrix=K,
            dist_coeffs=None,
            refine=False,
            covariance=True,
            sigma_px=0.5,
        ),
    ),
    "solve_square_normalized": (
        planarpose.solve_square_normalized,
        dict(corners=(CORNERS - 300) / 800, side_length=0.5),
    ),
    "solve_batch": (
        planarpose.solve_batch,
        dict(
            object_points=OBJ,
            image_points=IMG[None],
            camera_matrix=CAMERA,
            dist_coeffs=None,
            homography="ho",
            refine=True,
            covariance=True,
            sigma_px=None,
        ),
    ),
    "solve_square_batch": (
        planarpose.solve_square_batch,
        dict(
            corners=CORNERS[None],
            side_length=0.5,
            camera_matrix=K,
            dist_coeffs=np.zeros(5),
            refine=True,
            covariance=True,
            sigma_px=0.5,
        ),
    ),
    "solve_ransac": (
        planarpose.solve_ransac,
        dict(
            object_points=OBJ,
            image_points=IMG,
            camera_matrix=K,
            dist_coeffs=None,
            threshold=2.0,
            confidence=0.99,
            max_iterations=200,
            seed=1,
            quality=np.arange(len(OBJ), dtype=float),
            refine=True,
            min_inliers=5,
            covariance=True,
            sigma_px=None,
        ),
    ),
    "PoseFilter": (
        planarpose.PoseFilter,
        dict(
            angular_acceleration=0.3,
            linear_acceleration=0.15,
            gate_probability=0.99,
            restart_after_rejections=2,
            initial_angular_velocity=1.0,
            initial_linear_velocity=1.0,
        ),
    ),
    "PoseFilter.update": (FILTER.update, dict(rotation=R0, t=T0, covariance=COV)),
    "PoseFilter.predict": (FILTER.predict, dict(dt=1 / 30)),
    "estimate": (
        planarpose.estimate,
        dict(
            method="rpp_sp",
            object_points=OBJ,
            image_points=IMG,
            camera_matrix=K,
            dist_coeffs=None,
            homography="ho",
            seed=3,
            max_iterations=20,
            u0=None,
            covariance=True,
            sigma_px=None,
        ),
    ),
    "homography": (planarpose.homography, dict(model_points=OBJ[:, :2], image_points=IMG, method="ho")),
    "ippe": (planarpose.ippe, dict(v=[0.1, 0.0], J=[[0.5, 0.1], [0.0, 0.4]])),
    "p3p": (planarpose.p3p, dict(object_points=OBJ[:3] + [0, 0, 0.1], normalized_points=Q[:3])),
    "refine_pose": (
        planarpose.refine_pose,
        dict(
            object_points=OBJ,
            image_points=IMG,
            camera=K,
            rotation=R0,
            t=T0,
            dist_coeffs=None,
            cost="symmetric",
            max_iterations=10,
        ),
    ),
    "rodrigues": (planarpose.rodrigues, dict(rvec=[0.1, 0.2, 0.3])),
    "rotation_to_rvec": (planarpose.rotation_to_rvec, dict(R=R0)),
    "rotation_angle": (planarpose.rotation_angle, dict(Ra=R0, Rb=np.eye(3))),
    "square_object_points": (planarpose.square_object_points, dict(side_length=0.5)),
    "Camera": (planarpose.Camera, dict(K=K, dist=[0.1, 0, 0, 0], image_size=(640, 480), model="opencv")),
    "Camera.normalize": (CAMERA.normalize, dict(pixels=IMG)),
    "Camera.project": (CAMERA.project, dict(points_cam=OBJ + [0, 0, 5])),
    "Camera.distort": (CAMERA.distort, dict(normalized=Q)),
    "Camera.undistort": (CAMERA.undistort, dict(distorted=Q)),
    "Camera.project_points": (CAMERA.project_points, dict(object_points=OBJ, rotation=R0, t=T0)),
    "solve_pnp_generic": (
        planarpose.solve_pnp_generic,
        dict(
            objectPoints=OBJ,
            imagePoints=IMG,
            cameraMatrix=K,
            distCoeffs=None,
            useExtrinsicGuess=False,
            flags=planarpose.SOLVEPNP_IPPE,
            opencv_errors=True,
        ),
    ),
    "solve_pnp": (
        planarpose.solve_pnp,
        dict(
            objectPoints=planarpose.square_object_points(0.5),
            imagePoints=CORNERS,
            cameraMatrix=K,
            distCoeffs=None,
            flags=planarpose.SOLVEPNP_IPPE_SQUARE,
        ),
    ),
    "estimate_pose_single_markers": (
        planarpose.estimate_pose_single_markers,
        dict(corners=(CORNERS[None],), markerLength=0.5, cameraMatrix=K, distCoeffs=None, return_all=True),
    ),
}

CASES = [(name, arg) for name, (_, good) in CALLS.items() for arg in good]


def check_covariance(c) -> None:
    """A covariance is finite, symmetric and positive semi-definite."""
    assert c.shape == (6, 6) and np.isfinite(c).all()
    assert np.allclose(c, c.T, rtol=1e-12, atol=0) and np.linalg.eigvalsh(c).min() >= -1e-12 * np.abs(c).max()


def check_finite(result) -> None:
    """No non-finite value anywhere in a result (see the module docstring for the two
    documented exceptions)."""
    if isinstance(result, planarpose.Candidate):
        assert np.isfinite(result.R).all() and np.isfinite(result.t).all() and np.isfinite(result.rvec).all()
        assert abs(np.linalg.det(result.R) - 1) < 1e-9
        assert result.rms >= 0 and (np.isfinite(result.rms) or (result.rms == np.inf and not result.in_front))
        if result.covariance is not None:
            check_covariance(result.covariance)
    elif isinstance(result, planarpose.RobustSolution):
        check_finite(result.solution)
        inl = result.inliers
        assert inl.dtype == bool and inl.sum() == result.num_inliers >= 4
        assert result.inlier_ratio == result.num_inliers / len(inl) and result.iterations >= 1
    elif isinstance(result, planarpose.FilterOutput):
        assert np.isfinite(result.R).all() and np.isfinite(result.t).all() and np.isfinite(result.mahalanobis2)
        check_covariance(result.covariance)
        assert result.status in ("started", "fused", "rejected", "restarted")
    elif isinstance(result, planarpose.PoseFilter):
        assert not result.is_started and np.isfinite(result.gate)
    elif isinstance(result, planarpose.Solution):
        for c in result:
            check_finite(c)
        # rms2 / rms1 is +inf, as documented, only when the best candidate fits exactly.
        a = result.ambiguity
        assert a >= 1 and (np.isfinite(a) or result.best.rms == 0)
    elif isinstance(result, planarpose.BatchSolution):
        ok = result.ok
        arrays = (result.R, result.t, result.rvec) + (() if result.covariance is None else (result.covariance,))
        for a in arrays:
            assert np.isfinite(a[ok]).all() and np.isnan(a[~ok]).all()
        assert all(result.reasons[i] for i in np.flatnonzero(~ok)) and np.isnan(result.ambiguity[~ok]).all()
        for i in np.flatnonzero(ok):
            check_finite(result.solution(int(i)))
    elif isinstance(result, np.ndarray):
        assert np.isfinite(result).all()
    elif isinstance(result, (list, tuple)):
        for r in result:
            check_finite(r)
    elif isinstance(result, dict):
        for v in result.values():
            check_finite(v)
    elif isinstance(result, float):
        assert np.isfinite(result)


def call(f, kwargs):
    try:
        result = f(**kwargs)
    except PlanarPoseError as e:
        assert str(e), "a PlanarPoseError must say what is wrong"
        return None
    check_finite(result)
    return result


@pytest.mark.parametrize("name", sorted(CALLS))
def test_the_good_arguments_solve(name):
    f, good = CALLS[name]
    result = f(**good)  # no PlanarPoseError either
    check_finite(result)
    assert result is not None or name == "PoseFilter.predict"  # predict returns nothing


@pytest.mark.parametrize("name, arg", CASES, ids=[f"{n}-{a}" for n, a in CASES])
@SETTINGS
@given(value=GARBAGE)
def test_garbage_in_any_argument_is_a_planarpose_error_or_a_finite_result(name, arg, value):
    f, good = CALLS[name]
    call(f, {**good, arg: value})


@SETTINGS
@given(data=st.data())
def test_garbage_in_several_arguments_at_once(data):
    name = data.draw(st.sampled_from(sorted(CALLS)))
    f, good = CALLS[name]
    args = data.draw(st.lists(st.sampled_from(sorted(good)), min_size=1, max_size=min(4, len(good)), unique=True))
    call(f, {**good, **{a: data.draw(GARBAGE) for a in args}})


@pytest.mark.parametrize(
    "name, arg, value, match",
    [
        ("estimate", "seed", -1, "seed must be a non-negative integer"),
        ("estimate", "seed", 1.5, "seed must be a non-negative integer"),
        ("estimate", "max_iterations", -1, "max_iterations must be a non-negative integer"),
        ("refine_pose", "max_iterations", -1, "max_iterations must be a non-negative integer"),
        ("estimate", "max_iterations", 10**12, "max_iterations"),
        ("solve", "homography", None, "homography must be a string"),
        ("estimate", "homography", None, "homography must be a string"),
        ("solve", "refine", 1, "refine must be True or False"),
        ("solve_square", "refine", "yes", "refine must be True or False"),
        ("solve", "u0", [np.nan, 0.0], "u0 contains a non-finite value"),
        ("solve", "u0", [1.0], "u0 must have 2 or 3 coordinates"),
        ("solve_square", "side_length", "0.05", "side_length must be a number"),
        ("solve_square", "side_length", True, "side_length must be a number"),
        ("solve_square", "side_length", 2**2000, "side_length is too large"),
        ("solve_square", "camera_matrix", None, "camera_matrix must be"),
        ("estimate", "method", None, "method must be a string"),
        ("Camera", "model", "kannala_brandt", "unknown camera model"),
        ("solve_pnp_generic", "flags", 0, "planarpose solves SOLVEPNP_IPPE and SOLVEPNP_IPPE_SQUARE only"),
        ("solve_pnp_generic", "flags", "ippe", "flags must be an OpenCV solvePnP flag"),
        ("solve_pnp_generic", "useExtrinsicGuess", True, "useExtrinsicGuess must be False"),
        ("solve_pnp_generic", "opencv_errors", 1, "opencv_errors must be True or False"),
        ("estimate_pose_single_markers", "return_all", None, "return_all must be True or False"),
        ("solve", "covariance", 1, "covariance must be True or False"),
        ("solve", "sigma_px", -0.5, "sigma_px must be a finite number > 0"),
        ("solve", "sigma_px", "0.5", "sigma_px must be a number"),
        ("solve_square", "sigma_px", None, "sigma_px is required"),
        ("solve_square_batch", "sigma_px", None, "sigma_px is required"),
        ("solve_ransac", "threshold", 0.0, "threshold must be finite and > 0"),
        ("solve_ransac", "confidence", 1.0, "confidence must be in"),
        ("solve_ransac", "min_inliers", 3, "min_inliers must be at least 4"),
        ("solve_ransac", "quality", np.ones(3), "quality must have shape"),
        ("solve_ransac", "quality", np.full(len(OBJ), np.nan), "quality"),
        ("solve_ransac", "seed", -1, "seed must be a non-negative integer"),
        ("PoseFilter", "gate_probability", 1.0, "gate_probability must be in"),
        ("PoseFilter", "angular_acceleration", 0.0, "angular_acceleration"),
        ("PoseFilter.update", "covariance", np.eye(5), r"covariance must have shape \(6, 6\)"),
        ("PoseFilter.update", "covariance", -np.eye(6), "not symmetric positive definite"),
        ("PoseFilter.predict", "dt", -1.0, "dt must be finite and >= 0"),
    ],
)
def test_wrong_option_types_name_the_option(name, arg, value, match):
    f, good = CALLS[name]
    with pytest.raises(PlanarPoseError, match=match):
        f(**{**good, arg: value})


def _flip_while(arrays, stop):
    """Writes NaN over each (array, good values) pair and restores it, until ``stop``."""
    while not stop.is_set():
        for a, _ in arrays:
            a[:] = np.nan
        for a, good in arrays:
            a[:] = good


def test_inputs_changed_by_another_thread_never_give_a_wrong_success():
    """A thread flips the inputs between a valid state and NaN while solves run without the
    GIL: every result is the result of the valid input, bit for bit, or an error; never a NaN
    result reported as success (issue 8, item 6)."""
    M, n = 20000, 400
    good_corners = np.tile(CORNERS, (M, 1, 1))
    rng = np.random.default_rng(6)
    obj = np.hstack([rng.uniform(-1, 1, (n, 2)), np.zeros((n, 1))])
    good_img = project_px(obj, R0, T0) + rng.normal(0, 0.5, (n, 2))
    corners, img = good_corners.copy(), good_img.copy()
    expected = planarpose.solve_square(CORNERS, 0.5, K)
    expected_points = planarpose.solve(obj, good_img, K)
    stop = threading.Event()
    thread = threading.Thread(target=_flip_while, args=([(corners, good_corners), (img, good_img)], stop))
    thread.start()
    solved = failed = 0
    try:
        for _ in range(20):
            b = planarpose.solve_square_batch(corners, 0.5, K)
            ok = b.ok
            assert (b.R[ok] == np.array([c.R for c in expected])).all()
            assert (b.rms[ok] == np.array([c.rms for c in expected])).all()
            assert all("non-finite" in b.reasons[i] for i in np.flatnonzero(~ok))
            solved += int(ok.sum())
            failed += int((~ok).sum())
            try:
                s = planarpose.solve(obj, img, K)
            except PlanarPoseError as e:
                assert "non-finite" in str(e)
                continue
            assert all(np.array_equal(a.R, b.R) and a.rms == b.rms for a, b in zip(s, expected_points))
    finally:
        stop.set()
        thread.join()
    assert solved > 0
