"""Annotated images: axes, ids, outlines and pose summaries (drawing only, OpenCV)."""

from __future__ import annotations

from typing import Any, Sequence

import cv2
import numpy as np

from .geometry import Camera, project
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


def axes(img: np.ndarray, camera: Camera, R, t, length: float, thickness: int = 2, origin=(0.0, 0.0, 0.0)) -> None:
    """x red, y green, z blue, from ``origin`` (object frame) — only if in front of the camera."""
    o = np.asarray(origin, float)
    pts3 = np.array([o, o + [length, 0, 0], o + [0, length, 0], o + [0, 0, length]])
    cam_z = (pts3 @ np.asarray(R, float).T + np.asarray(t, float))[:, 2]
    if np.any(cam_z <= 0):
        return
    p = project(pts3, R, t, camera.K, camera.dist)
    if not np.all(np.isfinite(p)) or np.any(np.abs(p) > 1e5):
        return
    for k, col in ((1, (0, 0, 255)), (2, (0, 255, 0)), (3, (255, 0, 0))):
        cv2.line(img, _pt(p[0]), _pt(p[k]), col, thickness, cv2.LINE_AA)


def polygon(img: np.ndarray, pts: np.ndarray, color=GREEN, thickness: int = 2, closed=True) -> None:
    p = np.round(np.asarray(pts, float).reshape(-1, 1, 2)).astype(np.int32)
    cv2.polylines(img, [p], closed, color, thickness, cv2.LINE_AA)


def draw_marker_record(image: np.ndarray, rec: Any, camera: Camera, *, ambiguous_below: float = 1.5) -> np.ndarray:
    """Markers: outline, id, axes of the best candidate (the alternative too, thin, when the
    ambiguity rms2/rms1 is below ``ambiguous_below``); the board axes when there is a board."""
    out = to_bgr(image)
    L = rec.marker_length
    for m in rec.markers:
        ambiguous = bool(np.isfinite(m.ambiguity) and m.ambiguity < ambiguous_below)
        polygon(out, m.corners, YELLOW if ambiguous else GREEN, 1)
        cv2.circle(out, _pt(m.corners[0]), 3, RED, -1, cv2.LINE_AA)
        if m.candidates:
            c = m.refined or m.candidates[0]
            axes(out, camera, c.R, c.t, L * 0.75, 2)
            if ambiguous:
                axes(out, camera, m.candidates[1].R, m.candidates[1].t, L * 0.5, 1)
        label = f"{m.id}{'?' if ambiguous else ''}"
        text(out, label, m.corners[0] + [-4, -4], YELLOW if ambiguous else WHITE)
    if rec.board is not None:
        b = rec.board.pose
        axes(out, camera, b.R, b.t, 3 * L, 3)
        text(
            out,
            f"board: {len(rec.board.marker_ids)} markers, {rec.board.n_points} pts, rms {b.rms:.2f}px",
            (10, 22),
            CYAN,
        )
    return out


def draw_points(img: np.ndarray, pts: np.ndarray, color=GREEN, r: int = 2) -> None:
    for p in np.asarray(pts, float).reshape(-1, 2):
        if np.all(np.isfinite(p)):
            cv2.circle(img, _pt(p), r, color, -1, cv2.LINE_AA)


def draw_reprojection(
    image: np.ndarray,
    camera: Camera,
    object_points: np.ndarray,
    image_points: np.ndarray,
    R,
    t,
    *,
    axis_length: float,
    outline: Sequence | None = None,
    lines: Sequence[str] = (),
) -> np.ndarray:
    """Detected points (green), reprojected points (red), axes, an outline and text lines."""
    out = to_bgr(image)
    draw_points(out, image_points, GREEN, 3)
    draw_points(out, project(object_points, R, t, camera.K, camera.dist), RED, 1)
    if outline is not None:
        polygon(out, project(np.asarray(outline, float), R, t, camera.K, camera.dist), CYAN, 2)
    axes(out, camera, R, t, axis_length, 3)
    for k, s in enumerate(lines):
        text(out, s, (10, 22 + 20 * k), CYAN)
    return out
