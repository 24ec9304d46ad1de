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

Everything is checked before anything is allocated: sizes are whole numbers of at most
1000 markers or squares a side, lengths finite and positive, the ids within the dictionary;
board and dictionary files are read with a size cap by the strict YAML reader of
:mod:`planarpose._yaml` (no tags, no aliases) or as JSON, and a wrong type is an error naming
the entry, never coerced.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import planarpose

from .._files import BOARD_FILE_LIMIT, display_path, read_text_file
from .._yaml import YamlError, load_yaml, parse_decimal
from .geometry import compose, rigid_fit
from .validation import flag, integer, positive_finite, text

#: Markers (GridBoard) or squares (ChArUco) along one side of a board, at most.
MAX_BOARD_SIDE = 1000


def dictionary_names() -> list[str]:
    """Every predefined OpenCV dictionary name (ArUco, ArUco MIP and AprilTag families)."""
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


def get_dictionary(dictionary: Any) -> cv2.aruco.Dictionary:
    """An OpenCV dictionary from a name (``DICT_6X6_250``, ``6x6_250``, ``DICT_APRILTAG_36h11``,
    ``apriltag_36h11``; case-insensitive), a dictionary file (OpenCV YAML with ``nmarkers``,
    ``markersize``, ``marker_<i>`` bit strings and optionally ``maxCorrectionBits``) or a
    Dictionary."""
    if isinstance(dictionary, cv2.aruco.Dictionary):
        return dictionary
    if isinstance(dictionary, os.PathLike) or (
        isinstance(dictionary, str) and (Path(dictionary).suffix.lower() in (".yml", ".yaml", ".json"))
    ):
        return read_dictionary_file(dictionary)
    if isinstance(dictionary, str):
        key = dictionary.strip().upper().replace("-", "_")
        if not key.startswith("DICT_"):
            key = "DICT_" + key
        names = {n.upper(): n for n in dictionary_names()}
        if key not in names:
            raise planarpose.PlanarPoseError(
                f"unknown dictionary {dictionary!r}; choose one of: {', '.join(dictionary_names())}"
                " or give a dictionary file (.yml)"
            )
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, names[key]))
    raise planarpose.PlanarPoseError(f"cannot make a dictionary from {dictionary!r}")


def read_dictionary_file(path: Any) -> cv2.aruco.Dictionary:
    """A custom dictionary from an OpenCV dictionary file (YAML or JSON)."""
    shown = display_path(path)
    data = _read_mapping(path, "dictionary file")
    where = f"dictionary file {shown}"
    size = integer(data.get("markersize"), f"{where}: markersize", 3, 16)
    count = integer(data.get("nmarkers"), f"{where}: nmarkers", 1, 100_000)
    max_correction = integer(data.get("maxCorrectionBits", 0), f"{where}: maxCorrectionBits", 0, size * size)
    rows = []
    for i in range(count):
        bits = data.get(f"marker_{i}")
        if not isinstance(bits, str) or len(bits) != size * size or set(bits) - {"0", "1"}:
            raise planarpose.PlanarPoseError(
                f"{where}: marker_{i} must be a string of {size * size} characters 0 or 1, got {bits!r:.60}"
            )
        grid = (np.frombuffer(bits.encode("ascii"), dtype=np.uint8) - ord("0")).reshape(size, size)
        rows.append(cv2.aruco.Dictionary.getByteListFromBits(grid))
    return cv2.aruco.Dictionary(np.vstack(rows), size, max_correction)


def _read_mapping(path: Any, what: str) -> dict:
    """The top-level mapping of a YAML or JSON file (JSON when it starts with ``{``)."""
    shown = display_path(path)
    text_ = read_text_file(path, what, BOARD_FILE_LIMIT)
    if text_.lstrip().startswith("{"):
        try:
            data = json.loads(text_)
        except (ValueError, RecursionError) as e:
            raise planarpose.PlanarPoseError(f"{what} {shown}: invalid JSON: {e}") from None
    else:
        try:
            data = load_yaml(text_)
        except YamlError as e:
            raise planarpose.PlanarPoseError(f"{what} {shown}: invalid YAML: {e}") from None
    if not isinstance(data, dict):
        raise planarpose.PlanarPoseError(f"{what} {shown}: expected a mapping of named entries")
    return data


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
        self.kind = text(self.kind, "board type").lower()
        if self.kind not in ("grid", "charuco"):
            raise planarpose.PlanarPoseError(f"board type must be 'grid' or 'charuco', not {self.kind!r}")
        if not isinstance(self.size, (tuple, list)) or len(self.size) != 2:
            raise planarpose.PlanarPoseError(f"board size must be [x, y], got {self.size!r}")
        low = 2 if self.kind == "charuco" else 1
        unit = "squares" if self.kind == "charuco" else "markers"
        self.size = tuple(
            integer(v, f"board size ({unit} {axis})", low, MAX_BOARD_SIDE) for v, axis in zip(self.size, "xy")
        )
        self.marker_length = positive_finite(self.marker_length, "marker_length")
        self.dictionary = text(self.dictionary, "dictionary")
        if self.kind == "charuco":
            if self.square_length is None:
                raise planarpose.PlanarPoseError("charuco boards need square_length")
            self.square_length = positive_finite(self.square_length, "square_length")
            if not self.square_length > self.marker_length:
                raise planarpose.PlanarPoseError(
                    f"charuco boards need square_length > marker_length, got {self.square_length:g} and {self.marker_length:g}"
                )
            self.legacy = flag(self.legacy, "legacy")
        else:
            if self.separation is None:
                raise planarpose.PlanarPoseError("grid boards need a separation between markers")
            self.separation = positive_finite(self.separation, "separation")
            self.first_id = integer(self.first_id, "first_id", 0, 1_000_000)

    def marker_count(self) -> int:
        nx, ny = self.size
        return (nx * ny) // 2 if self.kind == "charuco" else nx * ny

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
            capacity = int(d.bytesList.shape[0])
            first = self.first_id if self.kind == "grid" else 0
            if first + self.marker_count() > capacity:
                raise planarpose.PlanarPoseError(
                    f"the {self.size[0]}x{self.size[1]} {self.kind} board needs marker ids {first}.."
                    f"{first + self.marker_count() - 1}, but the dictionary has {capacity} markers"
                )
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
        return rigid_fit(planarpose.square_object_points(self.marker_length), corners)

    def marker_pose(self, marker_id: int, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The camera pose of a marker's own frame (as solve_square gives it) when the board is
        at (R, t)."""
        return compose(R, t, *self.marker_in_board(marker_id))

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
    if not isinstance(spec, (str, os.PathLike)):
        raise planarpose.PlanarPoseError(
            f"board must be a file, a parameter string or a dict, not {type(spec).__name__}"
        )
    s = os.fsdecode(spec)
    if Path(s).suffix.lower() in (".json", ".yml", ".yaml"):
        data = _read_mapping(spec, "board file")
        try:
            return _board_from_dict(data, dictionary)
        except planarpose.PlanarPoseError as e:
            raise planarpose.PlanarPoseError(f"board file {display_path(spec)}: {e}") from None
    m = re.fullmatch(
        r"\s*(grid|charuco)\s*:\s*([0-9]{1,6})\s*[xX]\s*([0-9]{1,6})\s*:([^:]+):([^:]+)(?::([^:]*))?\s*", s
    )
    if m is None:
        raise planarpose.PlanarPoseError(
            f"cannot parse board {s!r}: give a JSON/YAML file, 'grid:5x7:0.04:0.01[:first_id]' or "
            "'charuco:5x7:0.04:0.02[:legacy]'"
        )
    kind, nx, ny, a, b, extra = m.groups()
    first, second = (_length(v, f"board {s!r}") for v in (a, b))
    size = (int(nx), int(ny))
    dict_name = dictionary or "DICT_6X6_250"
    if kind == "grid":
        first_id = 0
        if extra:
            if not extra.strip().isdigit():
                raise planarpose.PlanarPoseError(f"board {s!r}: first_id must be a whole number, got {extra!r}")
            first_id = int(extra)
        return BoardSpec("grid", size, marker_length=first, separation=second, dictionary=dict_name, first_id=first_id)
    if extra and extra.strip().lower() not in ("legacy", "1", "true", "0", "false", ""):
        raise planarpose.PlanarPoseError(f"board {s!r}: the last field must be 'legacy' (or nothing), got {extra!r}")
    legacy = bool(extra and extra.strip().lower() in ("legacy", "1", "true"))
    return BoardSpec("charuco", size, marker_length=second, square_length=first, dictionary=dict_name, legacy=legacy)


def _length(v: str, what: str) -> float:
    try:
        return parse_decimal(v)
    except ValueError as e:
        raise planarpose.PlanarPoseError(f"{what}: {e}") from None


_BOARD_KEYS = {
    "type",
    "kind",
    "size",
    "squares_x",
    "squares_y",
    "markers_x",
    "markers_y",
    "marker_length",
    "square_length",
    "separation",
    "marker_separation",
    "dictionary",
    "first_id",
    "legacy",
}


def _board_from_dict(d: dict, dictionary: str | None) -> BoardSpec:
    d = {str(k).lower(): v for k, v in d.items()}
    unknown = sorted(set(d) - _BOARD_KEYS)
    if unknown:
        raise planarpose.PlanarPoseError(
            f"unknown board entry {unknown[0]!r} (known: {', '.join(sorted(_BOARD_KEYS))})"
        )
    kind = d.get("type", d.get("kind"))
    if kind is None:
        raise planarpose.PlanarPoseError("board description needs type: grid or charuco")
    kind = text(kind, "board type").lower()
    size = d.get("size")
    if size is None:
        keys = ("squares_x", "squares_y") if kind == "charuco" else ("markers_x", "markers_y")
        if keys[0] not in d or keys[1] not in d:
            raise planarpose.PlanarPoseError(f"board description needs size: [x, y] (or {keys[0]}, {keys[1]})")
        size = [d[keys[0]], d[keys[1]]]
    if not isinstance(size, (list, tuple)) or len(size) != 2:
        raise planarpose.PlanarPoseError(f"board size must be [x, y], got {size!r}")
    dict_name = d.get("dictionary") if d.get("dictionary") is not None else (dictionary or "DICT_6X6_250")
    if "marker_length" not in d:
        raise planarpose.PlanarPoseError("board description is missing 'marker_length'")
    if kind == "charuco":
        if "square_length" not in d:
            raise planarpose.PlanarPoseError("board description is missing 'square_length'")
        return BoardSpec(
            "charuco",
            tuple(size),
            marker_length=d["marker_length"],
            square_length=d["square_length"],
            dictionary=dict_name,
            legacy=d.get("legacy", False),
        )
    if kind == "grid":
        separation = d.get("separation", d.get("marker_separation"))
        if separation is None:
            raise planarpose.PlanarPoseError("board description is missing 'separation'")
        return BoardSpec(
            "grid",
            tuple(size),
            marker_length=d["marker_length"],
            separation=separation,
            dictionary=dict_name,
            first_id=d.get("first_id", 0),
        )
    raise planarpose.PlanarPoseError(f"board type must be grid or charuco, not {kind!r}")
