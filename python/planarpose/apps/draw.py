"""Annotated images: axes, ids, outlines and pose summaries (drawing only, OpenCV)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

import planarpose

from ._opencv import cv2
from .media import to_bgr

GREEN = (40, 200, 40)
RED = (40, 40, 230)
YELLOW = (0, 215, 255)
CYAN = (230, 200, 0)
WHITE = (255, 255, 255)
BLACK = (0, 0, 0)


def _pt(p) -> tuple[int, int]:
    return round(float(p[0])), round(float(p[1]))


def text(img: np.ndarray, s: str, org, color=WHITE, scale: float | None = None) -> None:
    """Text with a dark outline, readable on any background."""
    scale = scale or max(0.5, img.shape[1] / 1400.0)
    th = max(1, round(scale * 2))
    # Hershey glyph advances grow with the stroke thickness, so the outline is drawn as offset
    # copies at the same thickness rather than one thicker pass (which would drift sideways).
    x, y = _pt(org)
    for dx, dy in ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, 1), (-1, 1), (1, -1)):
        cv2.putText(img, s, (x + dx, y + dy), cv2.FONT_HERSHEY_SIMPLEX, scale, BLACK, th, cv2.LINE_AA)
    cv2.putText(img, s, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, color, th, cv2.LINE_AA)


def project(camera: planarpose.Camera, points: Any, R, t) -> np.ndarray | None:
    """Pixels (N, 2) of object points under (R, t) (:meth:`planarpose.Camera.project_points`),
    or None when they cannot be drawn: a point on the camera plane, or a projection that is not
    finite or lies absurdly far outside any image."""
    try:
        p = camera.project_points(points, R, t)
    except planarpose.PlanarPoseError:
        return None
    if not np.all(np.isfinite(p)) or np.any(np.abs(p) > 1e5):
        return None
    return p


def axes(
    img: np.ndarray,
    camera: planarpose.Camera,
    R,
    t,
    length: float,
    thickness: int = 2,
    origin=(0.0, 0.0, 0.0),
    *,
    in_front: bool = True,
) -> None:
    """x red, y green, z blue, from ``origin`` (object frame). Nothing is drawn for a pose whose
    target is not in front of the camera (``in_front``, the candidate's flag) or whose axes do
    not project (see :func:`project`)."""
    if not in_front:
        return
    o = np.asarray(origin, float)
    p = project(camera, np.array([o, o + [length, 0, 0], o + [0, length, 0], o + [0, 0, length]]), R, t)
    if p is None:
        return
    for k, col in ((1, (0, 0, 255)), (2, (0, 255, 0)), (3, (255, 0, 0))):
        cv2.line(img, _pt(p[0]), _pt(p[k]), col, thickness, cv2.LINE_AA)


def polygon(img: np.ndarray, pts: np.ndarray, color=GREEN, thickness: int = 2, closed=True) -> None:
    p = np.round(np.asarray(pts, float).reshape(-1, 1, 2)).astype(np.int32)
    cv2.polylines(img, [p], closed, color, thickness, cv2.LINE_AA)


def draw_marker_record(
    image: np.ndarray, rec: Any, camera: planarpose.Camera, *, ambiguous_below: float = 1.5
) -> np.ndarray:
    """Markers: outline (red for a board marker the board pose rejected), id, axes of the best
    candidate (the alternative too, thin, when the ambiguity rms2/rms1 is below
    ``ambiguous_below``); the board axes when there is a board; each diamond's centre square
    and axes."""
    out = to_bgr(image)
    L = rec.marker_length
    for m in rec.markers:
        ambiguous = bool(np.isfinite(m.ambiguity) and m.ambiguity < ambiguous_below)
        colour = RED if m.board_inlier is False else (YELLOW if ambiguous else GREEN)
        polygon(out, m.corners, colour, 2 if m.board_inlier is False else 1)
        cv2.circle(out, _pt(m.corners[0]), 3, RED, -1, cv2.LINE_AA)
        if m.candidates:
            c = m.refined or m.candidates[0]
            axes(out, camera, c.R, c.t, L * 0.75, 2, in_front=c.in_front)
            if ambiguous:
                other = m.candidates[1]
                axes(out, camera, other.R, other.t, L * 0.5, 1, in_front=other.in_front)
        label = f"{m.id}{'?' if ambiguous else ''}{' out' if m.board_inlier is False else ''}"
        text(out, label, m.corners[0] + [-4, -4], RED if m.board_inlier is False else (YELLOW if ambiguous else WHITE))
    if rec.board is not None:
        b = rec.board.pose
        axes(out, camera, b.R, b.t, 3 * L, 3, in_front=b.in_front)
        rejected = f", {len(rec.board.rejected_ids)} rejected" if rec.board.rejected_ids else ""
        text(
            out,
            f"board: {len(rec.board.marker_ids)} markers{rejected}, {rec.board.n_points} pts, rms {b.rms:.2f}px",
            (10, 22),
            CYAN,
        )
    for d in rec.diamonds or []:
        polygon(out, d.corners, CYAN, 2)
        if d.candidates:
            c = d.refined or d.candidates[0]
            axes(out, camera, c.R, c.t, L, 2, in_front=c.in_front)
        text(out, "_".join(str(i) for i in d.ids), d.corners[0] + [-4, -8], CYAN)
    return out


def draw_points(img: np.ndarray, pts: np.ndarray, color=GREEN, r: int = 2) -> None:
    for p in np.asarray(pts, float).reshape(-1, 2):
        if np.all(np.isfinite(p)):
            cv2.circle(img, _pt(p), r, color, -1, cv2.LINE_AA)


def draw_reprojection(
    image: np.ndarray,
    camera: planarpose.Camera,
    object_points: np.ndarray,
    image_points: np.ndarray,
    R,
    t,
    *,
    axis_length: float,
    outline: np.ndarray | Sequence | None = None,
    lines: Sequence[str] = (),
    in_front: bool = True,
) -> np.ndarray:
    """Detected points (green), reprojected points (red), axes, an outline and text lines."""
    out = to_bgr(image)
    draw_points(out, image_points, GREEN, 3)
    reprojected = project(camera, object_points, R, t)
    if reprojected is not None:
        draw_points(out, reprojected, RED, 1)
    drawn_outline = None if outline is None else project(camera, outline, R, t)
    if drawn_outline is not None:
        polygon(out, drawn_outline, CYAN, 2)
    axes(out, camera, R, t, axis_length, 3, in_front=in_front)
    for k, s in enumerate(lines):
        text(out, s, (10, 22 + 20 * k), CYAN)
    return out
