"""planarpose against OpenCV's SOLVEPNP_IPPE / SOLVEPNP_IPPE_SQUARE: the same two poses where
OpenCV is well defined (to rounding for squares and four points, to a small fraction of the
noise's effect for n >= 5, where the homographies are normalised differently), and correct answers
where OpenCV is not."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import planarpose
from conftest import DATA, K, facing_pose, project_px, rodrigues, rot_err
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


# ---- Switching from OpenCV in one line ------------------------------------------------------


def test_flags_are_read_against_the_imported_opencv(monkeypatch):
    from planarpose.interop import OPENCV4_FLAGS, _is_square

    assert _is_square(cv2.SOLVEPNP_IPPE) is False and _is_square(cv2.SOLVEPNP_IPPE_SQUARE) is True
    assert _is_square(planarpose.SOLVEPNP_IPPE) is False and _is_square(planarpose.SOLVEPNP_IPPE_SQUARE) is True
    others = [n for n in dir(cv2) if n.startswith("SOLVEPNP_") and n not in ("SOLVEPNP_IPPE", "SOLVEPNP_IPPE_SQUARE")]
    assert "SOLVEPNP_ITERATIVE" in others
    for name in others:
        if name == "SOLVEPNP_MAX_COUNT":
            continue
        with pytest.raises(PlanarPoseError, match=f"is {name} in the imported OpenCV"):
            _is_square(getattr(cv2, name))
    if cv2.__version__.startswith("4."):
        table = {getattr(cv2, n): n for n in dir(cv2) if n.startswith("SOLVEPNP_") and n != "SOLVEPNP_MAX_COUNT"}
        assert table == OPENCV4_FLAGS
    # The values that did not move between OpenCV 4 and 5 agree with the documented 4.x table.
    for value in (0, 1, 2):
        assert OPENCV4_FLAGS[value] == next(
            n for n in dir(cv2) if n.startswith("SOLVEPNP_") and getattr(cv2, n) == value
        )
    # Without cv2 imported, integers follow OpenCV 4.x's numbering.
    monkeypatch.setitem(sys.modules, "cv2", None)
    assert _is_square(6) is False and _is_square(7) is True
    with pytest.raises(PlanarPoseError, match=r"SOLVEPNP_UPNP in OpenCV 4\.x's numbering"):
        _is_square(4)


def assert_same_pose(rvec_a, tvec_a, rvec_b, tvec_b, rot_tol, t_tol):
    Ra, Rb = planarpose.rodrigues(np.ravel(rvec_a)), planarpose.rodrigues(np.ravel(rvec_b))
    assert rot_err(Ra, Rb) < rot_tol
    assert np.linalg.norm(np.ravel(tvec_a) - np.ravel(tvec_b)) < t_tol * np.linalg.norm(tvec_b)


def test_solve_pnp_generic_returns_opencvs_types_and_error_definition(rng):
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    for _ in range(50):
        R, t = facing_pose(rng, max_tilt_deg=60)
        obj = np.hstack([rng.uniform(-1, 1, (12, 2)), np.zeros((12, 1))])
        img = cv2.projectPoints(obj, cv2.Rodrigues(R)[0], t, K, dist)[0] + rng.normal(0, 0.5, (12, 1, 2))
        theirs = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
        ours = planarpose.solve_pnp_generic(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE, opencv_errors=True)
        assert type(ours[0]) is type(theirs[0]) is int and ours[0] == theirs[0] == 2
        for a, b in zip(ours[1:], theirs[1:]):
            assert type(a) is type(b)
            for x, y in zip(a, b):
                assert x.shape == y.shape and x.dtype == y.dtype
        # Each OpenCV pose is one of ours, with OpenCV's error to its float precision.
        for rv, tv, e in zip(theirs[1], theirs[2], theirs[3].ravel()):
            i = min(range(2), key=lambda k: rot_err(planarpose.rodrigues(ours[1][k].ravel()), cv2.Rodrigues(rv)[0]))
            # OpenCV stops undistorting after a fixed iteration count; planarpose converges
            # (3.3e-6 rad apart at worst here, far below the pixel noise's effect).
            assert_same_pose(ours[1][i], ours[2][i], rv, tv, 2e-5, 2e-5)
            assert ours[3][i, 0] == pytest.approx(e, rel=1e-4)
        plain = planarpose.solve_pnp_generic(obj, img, K, dist)
        assert np.allclose(plain[3], ours[3] * np.sqrt(2), rtol=1e-12)


def rendered_marker_views(rng, dictionary, views, length=0.05):
    """Rendered views of one marker (id 7) with their true pose in the IPPE_SQUARE frame."""
    from planarpose.apps.render import look_at_pose, markers_scene, render

    px = 160
    scene = markers_scene(
        dictionary, [(7, -length / 2, -length / 2, length)], units_per_px=length / px, margin=length / 4
    )
    flip = np.diag([1.0, -1.0, -1.0])  # render frame (y down, z into the plane) -> IPPE_SQUARE's (y up)
    for _ in range(views):
        R, t = look_at_pose(
            rng.uniform(0.25, 0.6),
            rng.uniform(10, 65),
            rng.uniform(0, 360),
            rng.uniform(0, 360),
            offset=rng.uniform(-0.05, 0.05, 2),
        )
        img = render(scene, K, R, t, (640, 480), rng=rng)
        yield img, R @ flip, t


def test_replay_aruco_detect_markers_then_pose_with_one_line_changed(rng):
    """OpenCV's ArUco code path (detectMarkers, then the solvePnP(IPPE_SQUARE) loop that replaces
    estimatePoseSingleMarkers since OpenCV 4.7), with only the pose call changed, gives the same
    poses; estimate_pose_single_markers gives them in one call."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
    L = 0.05
    obj_points = np.array([[-L / 2, L / 2, 0], [L / 2, L / 2, 0], [L / 2, -L / 2, 0], [-L / 2, -L / 2, 0]], np.float32)
    seen = 0
    for img, R_true, t_true in rendered_marker_views(rng, dictionary, 12, L):
        corners, ids, _ = detector.detectMarkers(img)
        if ids is None or len(ids) == 0:
            continue
        assert ids.ravel().tolist() == [7]
        seen += 1
        rvecs, tvecs, obj = planarpose.estimate_pose_single_markers(corners, L, K, None)
        assert rvecs.shape == tvecs.shape == (1, 1, 3) and obj.shape == (4, 1, 3)
        for c, rv, tv in zip(corners, rvecs, tvecs):
            ok_cv, rv_cv, tv_cv = cv2.solvePnP(obj_points, c, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            ok_pp, rv_pp, tv_pp = planarpose.solve_pnp(obj_points, c, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            assert ok_cv and ok_pp is True and rv_pp.shape == rv_cv.shape == (3, 1)
            assert_same_pose(rv_pp, tv_pp, rv_cv, tv_cv, 1e-6, 1e-6)
            assert_same_pose(rv, tv, rv_cv, tv_cv, 1e-6, 1e-6)
            # And both are the true pose, to the rendering's sub-pixel accuracy.
            assert_same_pose(rv_pp, tv_pp, cv2.Rodrigues(R_true)[0], t_true, np.radians(3), 0.03)
        _, _, _, batch = planarpose.estimate_pose_single_markers(corners, L, K, None, return_all=True)
        assert batch.rvec.shape == (1, 2, 3) and np.array_equal(batch.rvec[:, 0], rvecs[:, 0])
    assert seen >= 10


def test_replay_on_opencvs_aruco_photo():
    path = DATA / "opencv_contrib_aruco" / "singlemarkersoriginal.jpg"
    if not path.is_file():
        pytest.skip(f"third-party data absent: {path}")
    K_photo, dist = planarpose.load_camera(DATA / "opencv_contrib_aruco" / "tutorial_camera_params.yml")
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_6X6_250)
    corners, ids, _ = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters()).detectMarkers(img)
    assert sorted(ids.ravel().tolist()) == [23, 40, 62, 98, 124, 203]
    L = 0.05
    obj_points = planarpose.square_object_points(L)
    rvecs, tvecs, _ = planarpose.estimate_pose_single_markers(corners, L, K_photo, dist)
    for c, rv, tv in zip(corners, rvecs, tvecs):
        _, rvs, tvs, _ = cv2.solvePnPGeneric(obj_points, c, K_photo, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        _, rv_pp, tv_pp = planarpose.solve_pnp(obj_points, c, K_photo, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        assert np.array_equal(rv_pp.ravel(), rv.ravel()) and np.array_equal(tv_pp.ravel(), tv.ravel())
        # OpenCV's best candidate is ours (its undistortion stops after a fixed iteration count:
        # the two agree to that convergence, well below the corners' noise).
        assert_same_pose(rv_pp, tv_pp, rvs[0], tvs[0], 1e-4, 1e-4)


def test_replay_calibrate_camera_then_solve_pnp_on_opencvs_chessboards():
    folder = DATA / "opencv_samples_chessboard"
    images = sorted(folder.glob("left*.jpg"))
    if not images:
        pytest.skip(f"third-party data absent: {folder}")
    pattern, square = (9, 6), 0.025
    objp = np.zeros((9 * 6, 3), np.float32)
    objp[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2) * square
    obj_all, img_all = [], []
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    for p in images:
        gray = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, pattern)
        if found:
            obj_all.append(objp)
            img_all.append(cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria))
    assert len(img_all) >= 10
    _, Kc, dist, rvecs_cal, tvecs_cal = cv2.calibrateCamera(obj_all, img_all, gray.shape[::-1], None, None)
    for objp_i, corners, rv_cal, tv_cal in zip(obj_all, img_all, rvecs_cal, tvecs_cal):
        ok, rv_cv, tv_cv = cv2.solvePnP(objp_i, corners, Kc, dist, flags=cv2.SOLVEPNP_IPPE)
        ok_pp, rv_pp, tv_pp = planarpose.solve_pnp(objp_i, corners, Kc, dist, flags=cv2.SOLVEPNP_IPPE)
        assert ok and ok_pp
        assert_same_pose(rv_pp, tv_pp, rv_cv, tv_cv, 1e-4, 1e-4)
        # The calibration's own (refined) extrinsics, to the corners' noise.
        assert_same_pose(rv_pp, tv_pp, rv_cal, tv_cal, np.radians(0.5), 5e-3)


def test_apriltag_corners_need_opencvs_order_and_rotations_stay_proper(rng):
    """AprilTag detections (pupil-apriltags; dt-apriltags and the apriltag C library share the
    order) list the corners in the reverse winding of OpenCV's: taken as they are they give the
    back-side mirror pose, with a small RMS; indexed with ``APRILTAG_CORNERS`` they give the true
    pose. Unlike estimate_tag_pose, whose orthogonal iteration can return reflections
    (det R = -1, AprilRobotics/apriltag #104, #181), planarpose never does."""
    apriltags = pytest.importorskip("pupil_apriltags", reason="pupil-apriltags is not installed")
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    detector = apriltags.Detector(families="tag36h11", quad_decimate=1.0)
    try:
        _check_apriltag_views(rng, detector, dictionary)
    finally:
        _close_apriltag_detector(detector)


def _close_apriltag_detector(detector) -> None:
    """Frees a pupil-apriltags Detector in the C library's order: the detector, then its tag
    families. Its own ``__del__`` frees the families first and the detector's teardown then reads
    them (a use-after-free that segfaults intermittently: pupil-labs/apriltags #46, #65)."""
    libc = detector.libc
    libc.apriltag_detector_destroy.restype = None
    libc.apriltag_detector_destroy(detector.tag_detector_ptr)
    for family, tf in detector.tag_families.items():
        destroy = getattr(libc, f"{family}_destroy")
        destroy.restype = None
        destroy(tf)
    detector.tag_detector_ptr = None  # its __del__ then does nothing


def _check_apriltag_views(rng, detector, dictionary) -> None:
    aruco = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    L = 0.05
    seen = reflections = 0
    for img, R_true, t_true in rendered_marker_views(rng, dictionary, 16, L):
        dets = detector.detect(img, estimate_tag_pose=True, camera_params=(fx, fy, cx, cy), tag_size=L)
        if not dets:
            continue
        (det,) = dets
        assert det.tag_id == 7
        seen += 1
        corners = det.corners[planarpose.APRILTAG_CORNERS]
        cv_corners, _, _ = aruco.detectMarkers(img)
        if len(cv_corners):  # the same corners as OpenCV's detector, in OpenCV's order
            assert np.abs(cv_corners[0][0] - corners).max() < 2.5
        sol = planarpose.solve_square(corners, L, K)
        assert rot_err(sol.best.R, R_true) < np.radians(3)
        assert np.linalg.norm(sol.best.t - t_true) < 0.03 * np.linalg.norm(t_true)
        as_is = planarpose.solve_square(det.corners, L, K)
        assert rot_err(as_is.best.R, R_true) > np.radians(170) and as_is.best.rms < 2.0
        for c in (*sol, *as_is):
            assert np.linalg.det(c.R) == pytest.approx(1.0, abs=1e-12)
        reflections += int(np.linalg.det(det.pose_R) < 0)
        if np.linalg.det(det.pose_R) > 0:  # apriltag's tag frame: ours turned 180 degrees about y
            assert rot_err(sol.best.R @ np.diag([-1.0, 1.0, -1.0]), det.pose_R) < np.radians(3)
    assert seen >= 12
    print(f"pupil-apriltags estimate_tag_pose: {reflections} reflections (det R = -1) in {seen} views")
