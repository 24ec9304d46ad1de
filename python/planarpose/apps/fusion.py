"""Board pose from many markers with wrong ones rejected: a consensus over the markers.

One wrongly detected marker (corners in the wrong order, shifted, or a wrong id, which puts its
corners at another place of the board) drags a least-squares board pose away from the truth;
rejecting markers by their residual under that pose then fails too, since the pose has already
bent towards the wrong one. So the markers vote first:

1. Hypotheses: every marker's four corners alone give the board pose, both IPPE candidates
   (:func:`planarpose.solve` on the marker's board-frame corners; with more than
   ``max_hypothesis_markers`` markers, a seeded sample of them).
2. Score: each hypothesis projects every marker's corners through the camera model
   (:meth:`planarpose.Camera.project_points`); a marker's residual is the RMS of its four
   corners' distances in pixels, and it agrees when that is at most ``threshold_px``. The score
   is MSAC's (Torr & Zisserman, CVIU 2000): the sum over markers of min(residual²,
   threshold²), lowest best.
3. Local optimisation (LO-RANSAC, Chum, Matas & Kittler, DAGM 2003): from the best hypotheses,
   the agreeing markers are solved together and the agreeing set recomputed until it no longer
   changes. A single small marker's pose is a few degrees off, so the markers far from it only
   join as the set grows.
4. Final fit (:func:`fit_board`): the consensus markers' corners (and any extra points, such as
   ChArUco's chessboard corners) solved together and refined (``solve(..., refine=True)``). A
   marker is an inlier when its residual under that pose is at most ``max(threshold_px,
   5 × the median residual of the inliers)``: the second term keeps every good marker of a
   board seen through a slightly wrong calibration, where all residuals grow together. The fit
   is repeated until the inliers no longer change.

Every pose, projection and residual comes from the Rust core; this module only counts votes.
The marker count is small (tens to hundreds), so the hypotheses are enumerated, not sampled,
and the result is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import planarpose

#: Hypotheses come from at most this many markers (a seeded sample beyond).
MAX_HYPOTHESIS_MARKERS = 64
#: Hypotheses refined by local optimisation, best scores first.
LOCAL_OPTIMISATIONS = 8
#: Rounds of local optimisation or of the final fit before the set is taken as it is.
MAX_ROUNDS = 10
#: The final inlier bound is at least this many times the inliers' median residual.
SPREAD_FACTOR = 5.0


def marker_residuals(
    camera: planarpose.Camera, board_corners: np.ndarray, image_corners: np.ndarray, R, t
) -> np.ndarray:
    """(M,) RMS reprojection error in pixels of each marker's 4 corners under the board pose
    (R, t); infinite where a corner does not project (on the camera plane)."""
    M = len(board_corners)
    try:
        projected = camera.project_points(board_corners.reshape(-1, 3), R, t).reshape(M, 4, 2)
    except planarpose.PlanarPoseError:
        return np.full(M, np.inf)
    rms = np.sqrt(np.mean(np.sum((projected - image_corners) ** 2, axis=2), axis=1))
    return np.where(np.isfinite(rms), rms, np.inf)


def point_residuals(camera: planarpose.Camera, object_points: np.ndarray, image_points: np.ndarray, R, t) -> np.ndarray:
    """(N,) reprojection distance in pixels of single points under (R, t)."""
    if len(object_points) == 0:
        return np.zeros(0)
    try:
        projected = camera.project_points(object_points, R, t)
    except planarpose.PlanarPoseError:
        return np.full(len(object_points), np.inf)
    d = np.linalg.norm(projected - image_points, axis=1)
    return np.where(np.isfinite(d), d, np.inf)


@dataclass
class Consensus:
    """The markers that agree on one board pose."""

    inliers: np.ndarray  # (M,) bool
    residuals: np.ndarray  # (M,) px, under the consensus pose
    R: np.ndarray
    t: np.ndarray
    hypotheses: int  # board poses tried (2 per marker used)


def _msac_cost(residuals: np.ndarray, threshold: float) -> float:
    return float(np.sum(np.minimum(residuals, threshold) ** 2))


def _solve_markers(camera, board_corners, image_corners, members) -> planarpose.Candidate | None:
    try:
        sol = planarpose.solve(board_corners[members].reshape(-1, 3), image_corners[members].reshape(-1, 2), camera)
    except planarpose.PlanarPoseError:
        return None
    return sol.best


def marker_consensus(
    camera: planarpose.Camera,
    board_corners: np.ndarray,
    image_corners: np.ndarray,
    threshold_px: float = 3.0,
    *,
    max_hypothesis_markers: int = MAX_HYPOTHESIS_MARKERS,
    seed: int = 0,
) -> Consensus | None:
    """Steps 1-3 of the module documentation on markers with board-frame corners (M, 4, 3) and
    detected image corners (M, 4, 2) in pixels. None when no marker gives a pose."""
    board_corners = np.asarray(board_corners, float).reshape(-1, 4, 3)
    image_corners = np.asarray(image_corners, float).reshape(-1, 4, 2)
    M = len(board_corners)
    sources = np.arange(M)
    if max_hypothesis_markers < M:
        sources = np.sort(np.random.default_rng(seed).choice(M, max_hypothesis_markers, replace=False))
    scored = []
    for i in sources:
        try:
            sol = planarpose.solve(board_corners[i], image_corners[i], camera)
        except planarpose.PlanarPoseError:
            continue
        for c in sol:
            res = marker_residuals(camera, board_corners, image_corners, c.R, c.t)
            scored.append((_msac_cost(res, threshold_px), res, c.R, c.t))
    if not scored:
        return None
    hypotheses = len(scored)
    scored.sort(key=lambda h: h[0])
    best = None
    seen: set[bytes] = set()
    for cost, res, R, t in scored:
        if len(seen) >= LOCAL_OPTIMISATIONS:
            break
        members = res <= threshold_px
        key = np.packbits(members).tobytes()
        if key in seen:
            continue
        seen.add(key)
        for _ in range(MAX_ROUNDS):
            if not members.any():
                break
            pose = _solve_markers(camera, board_corners, image_corners, members)
            if pose is None:
                break
            new_res = marker_residuals(camera, board_corners, image_corners, pose.R, pose.t)
            new_cost = _msac_cost(new_res, threshold_px)
            if new_cost > cost:
                break  # the joint fit is worse than what it started from: keep the start
            cost, res, R, t = new_cost, new_res, pose.R, pose.t
            new_members = res <= threshold_px
            if np.array_equal(new_members, members):
                break
            members = new_members
        if best is None or cost < best[0]:
            best = (cost, res, R, t)
    assert best is not None  # scored is non-empty and its first hypothesis is always optimised
    _, res, R, t = best
    return Consensus(res <= threshold_px, res, np.asarray(R), np.asarray(t), hypotheses)


@dataclass
class BoardFit:
    """The board pose from the inlier markers (and extra points), with every marker's residual."""

    initial: planarpose.Solution  # IPPE on the inliers' points, both candidates
    refined: planarpose.Solution  # the same, refined
    marker_inliers: np.ndarray  # (M,) bool
    marker_rms: np.ndarray  # (M,) px under refined.best
    point_inliers: np.ndarray  # (N,) bool, the extra points kept
    bound_px: float  # the final inlier bound
    n_points: int  # points in the final fit


def fit_board(
    camera: planarpose.Camera,
    board_corners: np.ndarray,
    image_corners: np.ndarray,
    inliers: np.ndarray,
    threshold_px: float = 3.0,
    extra_object: np.ndarray | None = None,
    extra_image: np.ndarray | None = None,
    *,
    covariance: bool = False,
    sigma_px: float | None = None,
) -> BoardFit:
    """Step 4 of the module documentation, from the consensus ``inliers`` (M,) bool.
    ``covariance``: the refined candidates carry their (6, 6) covariance over (rvec, t), for
    corner noise ``sigma_px`` (pixels; None: estimated from the residuals)."""
    board_corners = np.asarray(board_corners, float).reshape(-1, 4, 3)
    image_corners = np.asarray(image_corners, float).reshape(-1, 4, 2)
    extra_object = np.zeros((0, 3)) if extra_object is None else np.asarray(extra_object, float).reshape(-1, 3)
    extra_image = np.zeros((0, 2)) if extra_image is None else np.asarray(extra_image, float).reshape(-1, 2)
    members = np.asarray(inliers, bool).copy()
    points = np.ones(len(extra_object), bool)
    for round_ in range(MAX_ROUNDS):
        obj = np.concatenate([board_corners[members].reshape(-1, 3), extra_object[points]])
        img = np.concatenate([image_corners[members].reshape(-1, 2), extra_image[points]])
        refined = planarpose.solve(obj, img, camera, refine=True)
        R, t = refined.best.R, refined.best.t
        rms = marker_residuals(camera, board_corners, image_corners, R, t)
        bound = max(threshold_px, SPREAD_FACTOR * float(np.median(rms[members])))
        new_members = rms <= bound
        new_points = point_residuals(camera, extra_object, extra_image, R, t) <= bound
        if not new_members.any() or (np.array_equal(new_members, members) and np.array_equal(new_points, points)):
            break
        if round_ == MAX_ROUNDS - 1:
            break  # no fixed point: report the sets the last fit used
        members, points = new_members, new_points
    if covariance:
        refined = planarpose.solve(obj, img, camera, refine=True, covariance=True, sigma_px=sigma_px)
    initial = planarpose.solve(obj, img, camera)
    return BoardFit(initial, refined, members, rms, points, bound, len(obj))
