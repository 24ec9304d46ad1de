"""Checkerboard pose (§5.2): OpenCV finds the inner corners and refines them to sub-pixel
accuracy; planarpose gives the pose — both IPPE+HO candidates and the refined pose.

Object points follow OpenCV's ``calcChessboardCorners``: corner k = i·cols + j sits at
(j·square, i·square, 0) for row i, column j, in the order ``findChessboardCorners`` returns.

The §5.2 protocol (:func:`subpattern_errors`): the gold standard is the refined pose from all
corners; every m×m sub-grid of corners (m = 2 … min(cols, rows); m = 2 is one checker square,
4 points) is solved by each compared method and scored against the gold standard.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import planarpose

from ._opencv import cv2
from .geometry import CandidateRecord, as_camera, candidates_of
from .media import InputError, check_image, to_gray
from .outputs import REFINED_POSE_COLUMNS, refined_pose_cells
from .protocol import PAPER_METHODS, check_methods, score_methods
from .validation import integer, positive_finite

#: Inner corners along one side of a pattern, at most (bounds the allocation of object points).
MAX_PATTERN_SIDE = 1000


def parse_pattern(pattern: Any) -> tuple[int, int]:
    """``"9x6"`` or (9, 6) → (cols, rows) of inner corners, each 2 … 1000."""
    if isinstance(pattern, str):
        m = re.fullmatch(r"\s*([0-9]{1,7})\s*[xX]\s*([0-9]{1,7})\s*", pattern)
        if m is None:
            raise planarpose.PlanarPoseError(f"pattern must look like 9x6 (inner corners COLSxROWS), not {pattern!r}")
        values = (int(m.group(1)), int(m.group(2)))
    elif isinstance(pattern, (tuple, list)) and len(pattern) == 2:
        values = tuple(pattern)
    else:
        raise planarpose.PlanarPoseError(f"pattern must be 'COLSxROWS' or (cols, rows), not {pattern!r}")
    cols, rows = (integer(v, f"pattern {name}", 2, MAX_PATTERN_SIDE) for v, name in zip(values, ("columns", "rows")))
    return cols, rows


def object_points(pattern, square: float) -> np.ndarray:
    """(cols·rows, 3) board coordinates in OpenCV's corner order."""
    cols, rows = parse_pattern(pattern)
    square = positive_finite(square, "square size")
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    return np.c_[j.ravel() * square, i.ravel() * square, np.zeros(cols * rows)].astype(float)


def find_corners(image: np.ndarray, pattern, *, subpix_window: int = 11) -> np.ndarray | None:
    """Inner corners (N, 2) refined with cornerSubPix, or None when the pattern is not found."""
    cols, rows = parse_pattern(pattern)
    gray = to_gray(check_image(image))
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(gray, (cols, rows), flags=flags)
    if not found or corners is None:
        found, corners = cv2.findChessboardCornersSB(gray, (cols, rows), flags=cv2.CALIB_CB_ACCURACY)
        if not found or corners is None:
            return None
        return np.asarray(corners, float).reshape(-1, 2)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    w = subpix_window // 2
    corners = cv2.cornerSubPix(gray, corners, (w, w), (-1, -1), criteria)
    return np.asarray(corners, float).reshape(-1, 2)


@dataclass
class ChessboardRecord:
    """Pose of one checkerboard view: both IPPE+HO candidates, best first, and the refined pose."""

    source: str
    frame: int | None
    pattern: tuple[int, int]
    square: float
    corners: np.ndarray
    candidates: list[CandidateRecord]
    ambiguity: float
    refined: CandidateRecord | None
    subpatterns: list[dict] = field(default_factory=list)

    @property
    def pose(self) -> CandidateRecord:
        return self.refined or self.candidates[0]


#: Columns of the chessboard CSV, one row per image in input order: the final (refined) pose,
#: the IPPE+HO pose it started from, RMS errors in pixels.
CSV_FIELDS = ["source", "frame", "n"] + REFINED_POSE_COLUMNS


def csv_rows(record: dict) -> list[dict]:
    """The CSV row of a chessboard record in its JSON form."""
    return [
        {
            "source": record["source"],
            "frame": record["frame"],
            "n": len(record["corners"]),
            **refined_pose_cells(record),
        }
    ]


def pose_from_corners(
    corners: np.ndarray, obj: np.ndarray, camera: Any, *, refine: bool = True, homography: str = "ho"
) -> tuple[planarpose.Solution, CandidateRecord | None]:
    """(IPPE Solution: both candidates best first and the ambiguity; refined best pose or None)
    from given correspondences."""
    cam = as_camera(camera)
    sol = planarpose.solve(obj, corners, cam, homography=homography)
    refined = None
    if refine:
        refined = CandidateRecord.from_candidate(planarpose.solve(obj, corners, cam, refine=True).best)
    return sol, refined


def chessboard_pose(
    image: np.ndarray,
    camera: Any,
    pattern="9x6",
    square: float = 25.0,
    *,
    refine: bool = True,
    source: str = "<image>",
    frame: int | None = None,
    corners: np.ndarray | None = None,
) -> ChessboardRecord:
    """Detects the pattern (unless ``corners`` are given) and returns its pose.

    Raises :class:`InputError` when the pattern is not found.
    """
    pat = parse_pattern(pattern)
    if corners is None:
        corners = find_corners(image, pat)
        if corners is None:
            raise InputError(
                f"{source}{'' if frame is None else f' frame {frame}'}: no {pat[0]}x{pat[1]} chessboard found"
            )
    obj = object_points(pat, square)
    sol, refined = pose_from_corners(corners, obj, camera, refine=refine)
    return ChessboardRecord(
        source, frame, pat, float(square), np.asarray(corners, float), candidates_of(sol), sol.ambiguity, refined
    )


def subpattern_errors(
    corners: np.ndarray,
    pattern,
    square: float,
    camera: Any,
    *,
    methods: Sequence[str] = PAPER_METHODS,
    sizes: Sequence[int] | None = None,
    gold: CandidateRecord | None = None,
    source: str = "",
) -> list[dict]:
    """§5.2: every m×m sub-grid of corners, each method's error against the gold standard.

    ``gold`` defaults to the refined pose from all corners. Returns one row per (sub-pattern,
    method): source, m, i0, j0, n, method, rotation_deg, translation_pct (None on failure).
    """
    cam = as_camera(camera)
    cols, rows = parse_pattern(pattern)
    obj = object_points((cols, rows), square)
    corners = np.asarray(corners, float).reshape(-1, 2)
    if len(corners) != cols * rows:
        raise planarpose.PlanarPoseError(f"a {cols}x{rows} pattern has {cols * rows} corners, got {len(corners)}")
    if gold is None:
        sol, refined = pose_from_corners(corners, obj, cam, refine=True)
        gold = refined or CandidateRecord.from_candidate(sol.best)
    methods = check_methods(methods)
    largest = min(cols, rows)
    sizes = [integer(m, "sub-pattern size", 2, largest) for m in sizes] if sizes else list(range(2, largest + 1))
    grid = np.arange(cols * rows).reshape(rows, cols)
    out = []
    for m in sizes:
        for i0 in range(rows - m + 1):
            for j0 in range(cols - m + 1):
                idx = grid[i0 : i0 + m, j0 : j0 + m].ravel()
                res = score_methods(methods, obj[idx], corners[idx], cam, gold)
                for meth, e in res.items():
                    out.append(
                        {
                            "source": source,
                            "m": m,
                            "i0": i0,
                            "j0": j0,
                            "n": len(idx),
                            "method": meth,
                            "rotation_deg": None if e is None else e["rotation_deg"],
                            "translation_pct": None if e is None else e["translation_pct"],
                        }
                    )
    return out
