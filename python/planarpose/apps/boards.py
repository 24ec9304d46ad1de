"""ArUco dictionaries and marker boards (GridBoard, ChArUco) for the marker application.

A board is described either by a small JSON/YAML file::

    # GridBoard                                # ChArUco board
    type: grid                                 type: charuco
    size: [5, 7]        # markers x, y         size: [5, 7]          # squares x, y
    marker_length: 0.04                        square_length: 0.04
    separation: 0.01                           marker_length: 0.02
    dictionary: DICT_6X6_250   # optional      dictionary: DICT_6X6_250
    first_id: 0                # optional      legacy: false         # optional

or by OpenCV's parameters in one string: ``grid:5x7:0.04:0.01[:first_id]`` (markers x×y, marker
length, separation) or ``charuco:5x7:0.04:0.02[:legacy]`` (squares x×y, square length, marker
length). Board coordinates are OpenCV's: origin at the board's top-left, x right, y down,
z into the board; lengths in the user's unit (the poses' translations come out in that unit).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import planarpose

from .geometry import rigid_fit, square_object_points


def dictionary_names() -> list[str]:
    """Every predefined OpenCV dictionary name (ArUco, ArUco MIP and AprilTag families)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


def get_dictionary(dictionary: Any) -> cv2.aruco.Dictionary:
    """An OpenCV dictionary from a name (``DICT_6X6_250``, ``6x6_250``, ``DICT_APRILTAG_36h11``,
    ``apriltag_36h11``; case-insensitive), a dictionary file (OpenCV YAML with ``nmarkers``,
    ``markersize``, ``marker_<i>``) or a Dictionary."""
    if isinstance(dictionary, cv2.aruco.Dictionary):
        return dictionary
    if isinstance(dictionary, os.PathLike) or (
        isinstance(dictionary, str) and (Path(dictionary).suffix.lower() in (".yml", ".yaml", ".json", ".xml"))
    ):
        path = Path(dictionary)
        if not path.is_file():
            raise planarpose.PlanarPoseError(f"dictionary file not found: {path}")
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
        try:
            d = cv2.aruco.Dictionary()
            if not fs.isOpened() or not d.readDictionary(fs.root()):
                raise planarpose.PlanarPoseError(f"{path}: not an OpenCV dictionary file")
        finally:
            fs.release()
        return d
    if isinstance(dictionary, str):
        key = dictionary.strip().upper().replace("-", "_")
        if not key.startswith("DICT_"):
            key = "DICT_" + key
        names = {n.upper(): n for n in dictionary_names()}
        if key not in names:
            raise planarpose.PlanarPoseError(
                f"unknown dictionary {dictionary!r}; choose one of: {', '.join(dictionary_names())}"
                " or give a dictionary file"
            )
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, names[key]))
    raise planarpose.PlanarPoseError(f"cannot make a dictionary from {dictionary!r}")


@dataclass
class BoardSpec:
    """A planar marker board: where each marker's corners lie in the board frame."""

    kind: str  # "grid" or "charuco"
    size: tuple[int, int]  # grid: markers (x, y); charuco: squares (x, y)
    marker_length: float
    square_length: float | None = None  # charuco only
    separation: float | None = None  # grid only
    dictionary: str = "DICT_6X6_250"
    first_id: int = 0  # grid only
    legacy: bool = False  # charuco only (OpenCV < 4.6 layout for even row counts)
    _cv: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.kind = self.kind.lower()
        if self.kind not in ("grid", "charuco"):
            raise planarpose.PlanarPoseError(f"board type must be 'grid' or 'charuco', not {self.kind!r}")
        self.size = (int(self.size[0]), int(self.size[1]))
        if min(self.size) < 1 or (self.kind == "charuco" and min(self.size) < 2):
            raise planarpose.PlanarPoseError(f"invalid board size {self.size}")
        if not self.marker_length > 0:
            raise planarpose.PlanarPoseError("marker_length must be positive")
        if self.kind == "charuco":
            if self.square_length is None or not self.square_length > self.marker_length:
                raise planarpose.PlanarPoseError("charuco boards need square_length > marker_length")
        elif self.separation is None or not self.separation > 0:
            raise planarpose.PlanarPoseError("grid boards need a separation > 0 (OpenCV's rule)")

    def to_dict(self) -> dict:
        d = {
            "type": self.kind,
            "size": list(self.size),
            "marker_length": self.marker_length,
            "dictionary": self.dictionary,
        }
        if self.kind == "charuco":
            d.update(square_length=self.square_length, legacy=self.legacy)
        else:
            d.update(separation=self.separation, first_id=self.first_id)
        return d

    def cv_board(self, dictionary: Any = None) -> cv2.aruco.Board:
        """The OpenCV board object (built once)."""
        if self._cv is None:
            d = get_dictionary(dictionary if dictionary is not None else self.dictionary)
            if self.kind == "charuco":
                b = cv2.aruco.CharucoBoard(self.size, float(self.square_length), float(self.marker_length), d)
                if self.legacy:
                    b.setLegacyPattern(True)
            else:
                n = self.size[0] * self.size[1]
                ids = np.arange(self.first_id, self.first_id + n, dtype=np.int32)
                b = cv2.aruco.GridBoard(self.size, float(self.marker_length), float(self.separation), d, ids)
            self._cv = b
        return self._cv

    def marker_corners(self) -> dict[int, np.ndarray]:
        """Board-frame corners (4, 3) of every marker, by id, in ArUco corner order."""
        b = self.cv_board()
        ids = np.asarray(b.getIds()).ravel()
        pts = np.asarray(b.getObjPoints(), dtype=float).reshape(-1, 4, 3)
        return {int(i): p for i, p in zip(ids, pts)}

    def marker_in_board(self, marker_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) mapping the marker's own frame (as used by solve_square) into the board frame."""
        corners = self.marker_corners()[int(marker_id)]
        return rigid_fit(square_object_points(self.marker_length), corners)

    def chessboard_corners(self) -> np.ndarray | None:
        if self.kind != "charuco":
            return None
        return np.asarray(self.cv_board().getChessboardCorners(), dtype=float).reshape(-1, 3)

    def extent(self) -> tuple[float, float]:
        """Width and height of the board in its units."""
        if self.kind == "charuco":
            return self.size[0] * self.square_length, self.size[1] * self.square_length
        nx, ny = self.size
        return (
            nx * self.marker_length + (nx - 1) * self.separation,
            ny * self.marker_length + (ny - 1) * self.separation,
        )


def parse_board(spec: Any, dictionary: str | None = None) -> BoardSpec:
    """A :class:`BoardSpec` from a BoardSpec, a dict, a JSON/YAML file or a parameter string."""
    if isinstance(spec, BoardSpec):
        return spec
    if isinstance(spec, dict):
        return _board_from_dict(spec, dictionary)
    s = str(spec)
    p = Path(s)
    if p.suffix.lower() in (".json", ".yml", ".yaml"):
        if not p.is_file():
            raise planarpose.PlanarPoseError(f"board file not found: {p}")
        text = p.read_text(encoding="utf-8")
        if p.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text.replace("%YAML:1.0", "", 1))
        if not isinstance(data, dict):
            raise planarpose.PlanarPoseError(f"{p}: a board file holds a mapping")
        return _board_from_dict(data, dictionary)
    parts = s.split(":")
    try:
        kind = parts[0].lower()
        nx, ny = (int(v) for v in parts[1].lower().split("x"))
        a, b = float(parts[2]), float(parts[3])
        extra = parts[4] if len(parts) > 4 else None
    except (IndexError, ValueError):
        raise planarpose.PlanarPoseError(
            f"cannot parse board {s!r}: give a JSON/YAML file, 'grid:5x7:0.04:0.01[:first_id]' or "
            "'charuco:5x7:0.04:0.02[:legacy]'"
        ) from None
    dict_name = dictionary or "DICT_6X6_250"
    if kind == "grid":
        return BoardSpec(
            "grid", (nx, ny), marker_length=a, separation=b, dictionary=dict_name, first_id=int(extra) if extra else 0
        )
    if kind == "charuco":
        return BoardSpec(
            "charuco",
            (nx, ny),
            marker_length=b,
            square_length=a,
            dictionary=dict_name,
            legacy=bool(extra and extra.lower() in ("legacy", "1", "true")),
        )
    raise planarpose.PlanarPoseError(f"board type must be grid or charuco, not {kind!r}")


def _board_from_dict(d: dict, dictionary: str | None) -> BoardSpec:
    d = {str(k).lower(): v for k, v in d.items()}
    kind = str(d.get("type", d.get("kind", ""))).lower()
    size = d.get("size")
    if size is None:
        keys = ("squares_x", "squares_y") if kind == "charuco" else ("markers_x", "markers_y")
        size = (d.get(keys[0]), d.get(keys[1]))
    try:
        size = (int(size[0]), int(size[1]))
    except (TypeError, ValueError, IndexError):
        raise planarpose.PlanarPoseError("board description needs size: [x, y]") from None
    dict_name = str(d.get("dictionary") or dictionary or "DICT_6X6_250")
    try:
        if kind == "charuco":
            return BoardSpec(
                "charuco",
                size,
                marker_length=float(d["marker_length"]),
                square_length=float(d["square_length"]),
                dictionary=dict_name,
                legacy=bool(d.get("legacy", False)),
            )
        if kind == "grid":
            return BoardSpec(
                "grid",
                size,
                marker_length=float(d["marker_length"]),
                separation=float(d.get("separation", d.get("marker_separation"))),
                dictionary=dict_name,
                first_id=int(d.get("first_id", 0)),
            )
    except KeyError as e:
        raise planarpose.PlanarPoseError(f"board description is missing {e.args[0]!r}") from None
    except TypeError:
        raise planarpose.PlanarPoseError("board description has a missing or invalid length") from None
    raise planarpose.PlanarPoseError("board description needs type: grid or charuco")
