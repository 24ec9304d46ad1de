"""ArUco dictionaries and marker boards for the marker application: OpenCV's GridBoard and
ChArUco boards, boards of any marker layout, and ChArUco diamonds.

A board is described either by a small JSON/YAML file::

    # GridBoard                                # ChArUco board
    type: grid                                 type: charuco
    size: [5, 7]        # markers x, y         size: [5, 7]          # squares x, y
    marker_length: 0.04                        square_length: 0.04
    separation: 0.01                           marker_length: 0.02
    dictionary: DICT_6X6_250   # optional      dictionary: DICT_6X6_250
    first_id: 0                # optional      legacy: false         # optional

    # any layout: marker id -> its 4 corners   # ChArUco diamond (3x3 squares, 4 markers)
    type: layout                               type: diamond
    dictionary: DICT_6X6_250   # optional      square_length: 0.04
    markers:                                   marker_length: 0.024
      0: [[0, 0], [0.04, 0], [0.04, 0.04], [0, 0.04]]        ids: [45, 68, 28, 74]  # optional
      7: [[0.1, 0, 0], [0.14, 0, 0], [0.14, 0.04, 0], [0.1, 0.04, 0]]

or by OpenCV's parameters in one string: ``grid:5x7:0.04:0.01[:first_id]`` (markers x×y, marker
length, separation), ``charuco:5x7:0.04:0.02[:legacy]`` (squares x×y, square length, marker
length) or ``diamond:0.04:0.024[:45,68,28,74]`` (square length, marker length, the four marker
ids of one diamond; without them every diamond found). Board coordinates are OpenCV's: origin
at the board's top-left, x right, y down, z into the board; lengths in the user's unit (the
poses' translations come out in that unit).

A layout's corners are ``[x, y]`` (on z = 0) or ``[x, y, z]`` in board units, in ArUco's corner
order (the printed marker's top-left, top-right, bottom-right, bottom-left); ``markers`` may
also be a list of ``{id: 0, corners: [...]}``. It is validated when read: ids are whole numbers
without duplicates, each marker has 4 distinct corners forming a convex quadrilateral in the
same winding as every other marker, and all corners lie on one plane (the core's coplanarity
rule, relative to their spread). ``marker_length`` (optional) is the side used for
single-marker poses of markers that are not on the board; a marker on the board is posed with
its own mean side.

Everything is checked before anything is allocated: sizes are whole numbers of at most
1000 markers or squares a side, lengths finite and positive, the ids within the dictionary;
board and dictionary files are read with a size cap by the strict YAML reader of
:mod:`planarpose._yaml` (no tags, no aliases, no duplicate keys) or as JSON (duplicate keys
refused too), and a wrong type is an error naming the entry, never coerced.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import planarpose

from .._files import BOARD_FILE_LIMIT, display_path, read_text_file
from .._yaml import YamlError, load_yaml, parse_decimal
from ._opencv import cv2
from .geometry import compose, rigid_fit
from .validation import finite, flag, integer, positive_finite, text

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
            data = json.loads(text_, object_pairs_hook=_unique_keys)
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


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    """A JSON object, refusing a key given twice (json.loads would keep the last silently)."""
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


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
        nx, ny = (integer(v, f"board size ({unit} {axis})", low, MAX_BOARD_SIDE) for v, axis in zip(self.size, "xy"))
        self.size = (nx, ny)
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
                assert self.square_length is not None  # __post_init__ requires it of charuco boards
                b = cv2.aruco.CharucoBoard(self.size, float(self.square_length), float(self.marker_length), d)
                if self.legacy:
                    b.setLegacyPattern(True)
            else:
                n = self.size[0] * self.size[1]
                ids = np.arange(self.first_id, self.first_id + n, dtype=np.int32)
                assert self.separation is not None  # __post_init__ requires it of grid boards
                b = cv2.aruco.GridBoard(self.size, float(self.marker_length), float(self.separation), d, ids)
            self._cv = b
        return self._cv

    def marker_corners(self) -> dict[int, np.ndarray]:
        """Board-frame corners (4, 3) of every marker, by id, in ArUco corner order."""
        b = self.cv_board()
        ids = np.asarray(b.getIds()).ravel()
        pts = np.asarray(b.getObjPoints(), dtype=float).reshape(-1, 4, 3)
        return {int(i): p for i, p in zip(ids, pts)}

    def marker_side(self, marker_id: int) -> float:
        """Side of a marker of the board (every marker of a GridBoard or ChArUco has the same)."""
        return float(self.marker_length)

    def marker_in_board(self, marker_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) mapping the marker's own frame (as used by solve_square) into the board frame."""
        return _square_in_board(self.marker_corners()[int(marker_id)], self.marker_side(marker_id))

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
            assert self.square_length is not None  # __post_init__ requires it of charuco boards
            return self.size[0] * self.square_length, self.size[1] * self.square_length
        assert self.separation is not None  # __post_init__ requires it of grid boards
        nx, ny = self.size
        return (
            nx * self.marker_length + (nx - 1) * self.separation,
            ny * self.marker_length + (ny - 1) * self.separation,
        )


#: Markers of a layout board, at most (a 1 MiB board file holds about 10 000).
MAX_LAYOUT_MARKERS = 100_000

#: A layout marker's corners must be this far apart, relative to the marker's size, and each of
#: its four corner triangles this large, relative to its longest edge squared (a square: 0.5).
_DISTINCT_CORNERS = 1e-6
_CORNER_TRIANGLE = 1e-3


def _square_in_board(corners: np.ndarray, side: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a square marker's own frame (solve_square's) in the board frame, from its four
    board corners in ArUco order."""
    return rigid_fit(planarpose.square_object_points(side), corners)


def _mean_side(corners: np.ndarray) -> float:
    """Mean edge length of a quadrilateral (4, 3)."""
    return float(np.mean(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)))


@dataclass
class LayoutBoard:
    """A planar board of any marker layout: the board-frame corners (4, 3) of each marker, by id,
    in ArUco corner order (see the module documentation for the file format and the checks)."""

    markers: dict[int, np.ndarray]
    dictionary: str = "DICT_6X6_250"
    marker_length: float | None = None
    kind: str = field(default="layout", init=False)
    _cv: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.markers, dict) or not self.markers:
            raise planarpose.PlanarPoseError("a layout board needs markers: a mapping of marker id -> 4 corners")
        if len(self.markers) > MAX_LAYOUT_MARKERS:
            raise planarpose.PlanarPoseError(f"a layout board holds at most {MAX_LAYOUT_MARKERS} markers")
        markers = {}
        for key, corners in self.markers.items():
            marker_id = _marker_id(key)
            if marker_id in markers:
                raise planarpose.PlanarPoseError(f"marker {marker_id} is given twice")
            markers[marker_id] = _layout_corners(corners, f"marker {marker_id}")
        self.markers = dict(sorted(markers.items()))
        self.dictionary = text(self.dictionary, "dictionary")
        if self.marker_length is not None:
            self.marker_length = positive_finite(self.marker_length, "marker_length")
        _check_layout(self.markers)
        if self.marker_length is None:
            self.marker_length = float(np.median([_mean_side(c) for c in self.markers.values()]))

    def marker_count(self) -> int:
        return len(self.markers)

    def to_dict(self) -> dict:
        return {
            "type": "layout",
            "dictionary": self.dictionary,
            "marker_length": self.marker_length,
            "markers": {str(i): c.tolist() for i, c in self.markers.items()},
        }

    def cv_board(self, dictionary: Any = None) -> cv2.aruco.Board:
        """OpenCV's custom Board of this layout (built once; the ids must be in the dictionary)."""
        if self._cv is None:
            d = get_dictionary(dictionary if dictionary is not None else self.dictionary)
            capacity = int(d.bytesList.shape[0])
            largest = max(self.markers)
            if largest >= capacity:
                raise planarpose.PlanarPoseError(
                    f"the layout board uses marker id {largest}, but the dictionary has {capacity} markers"
                )
            ids = np.array(list(self.markers), dtype=np.int32)
            obj = [c.astype(np.float32) for c in self.markers.values()]
            self._cv = cv2.aruco.Board(obj, d, ids)
        return self._cv

    def marker_corners(self) -> dict[int, np.ndarray]:
        """Board-frame corners (4, 3) of every marker, by id, in ArUco corner order."""
        return self.markers

    def marker_side(self, marker_id: int) -> float:
        """The mean side of a marker of the layout (a printed board may be slightly anisotropic)."""
        return _mean_side(self.markers[int(marker_id)])

    def marker_in_board(self, marker_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) mapping the marker's own frame (as used by solve_square) into the board frame:
        the best rigid fit of a square of the marker's mean side to its corners."""
        return _square_in_board(self.markers[int(marker_id)], self.marker_side(marker_id))

    def marker_pose(self, marker_id: int, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The camera pose of a marker's own frame (as solve_square gives it) when the board is
        at (R, t)."""
        return compose(R, t, *self.marker_in_board(marker_id))

    def chessboard_corners(self) -> None:
        return None

    def extent(self) -> tuple[float, float]:
        """Width and height (x and y ranges) of the markers' corners, in board units."""
        pts = np.concatenate(list(self.markers.values()))
        span = pts.max(0) - pts.min(0)
        return float(span[0]), float(span[1])


def _marker_id(key: Any) -> int:
    """A marker id from a mapping key or an ``id`` entry: a whole number (YAML and JSON keys are
    text), 0 … 1 000 000."""
    if isinstance(key, str) and key.strip().isdigit():
        key = int(key.strip())
    return integer(key, f"marker id {key!r}", 0, 1_000_000)


def _layout_corners(corners: Any, what: str) -> np.ndarray:
    """(4, 3) board-frame corners from 4 entries [x, y] or [x, y, z] of finite numbers."""
    if not isinstance(corners, (list, tuple)) or len(corners) != 4:
        raise planarpose.PlanarPoseError(f"{what}: expected 4 corners [x, y] or [x, y, z], got {corners!r:.80}")
    out = np.zeros((4, 3))
    for k, corner in enumerate(corners):
        if not isinstance(corner, (list, tuple)) or len(corner) not in (2, 3):
            raise planarpose.PlanarPoseError(f"{what}: corner {k} must be [x, y] or [x, y, z], got {corner!r:.60}")
        out[k, : len(corner)] = [finite(v, f"{what}: corner {k}") for v in corner]
    return out


def _check_layout(markers: dict[int, np.ndarray]) -> None:
    """Distinct corners per marker, every marker a non-degenerate convex quadrilateral of the
    same winding as the others (in a view of the plane), and one plane for all of them (the
    core's coplanarity rule: the view is solved)."""
    for marker_id, c in markers.items():
        d = np.linalg.norm(c[:, None] - c[None], axis=2)
        i, j = np.triu_indices(4, 1)
        k = int(np.argmin(d[i, j]))
        if not d[i[k], j[k]] > _DISTINCT_CORNERS * d.max():
            raise planarpose.PlanarPoseError(f"marker {marker_id}: corners {i[k]} and {j[k]} coincide")
    ids = list(markers)
    points = np.concatenate([markers[i] for i in ids])
    image = _plane_view(points)
    windings = []
    for n, marker_id in enumerate(ids):
        q = image[4 * n : 4 * n + 4]
        edges = np.roll(q, -1, axis=0) - q
        # Signed areas (×2) of the triangles at each corner: one sign for a convex quadrilateral.
        turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        scale = float(np.max(np.sum(edges**2, axis=1)))
        if not np.min(np.abs(turns)) > 2 * _CORNER_TRIANGLE * scale or not (np.all(turns > 0) or np.all(turns < 0)):
            raise planarpose.PlanarPoseError(
                f"marker {marker_id}: its corners do not form a convex quadrilateral (three are in a line, "
                "or they are not in ArUco's order around the marker)"
            )
        windings.append(np.sign(turns[0]))
    majority = 1.0 if windings.count(1.0) >= windings.count(-1.0) else -1.0
    wrong = [marker_id for marker_id, w in zip(ids, windings) if w != majority]
    if wrong:
        raise planarpose.PlanarPoseError(
            f"marker {wrong[0]}: its corners go round the other way from the other markers' (ArUco's order is "
            "top-left, top-right, bottom-right, bottom-left of the printed marker)"
        )
    try:
        planarpose.solve(points, image, np.eye(3))
    except planarpose.PlanarPoseError as e:
        raise planarpose.PlanarPoseError(f"the markers' corners are not a plane target: {e}") from None


def _plane_view(points: np.ndarray) -> np.ndarray:
    """Normalised image points of a synthetic view of the layout by the core's projection: the
    camera 3 radii from the centroid, looking along whichever board axis sees the plane best
    (the view straight along z for a flat z = const layout)."""
    centre = points.mean(0)
    radius = float(np.max(np.linalg.norm(points - centre, axis=1)))
    camera = planarpose.Camera(np.eye(3))
    best, best_area = None, -1.0
    for rvec in ([0.0, 0.0, 0.0], [np.pi / 2, 0.0, 0.0], [0.0, np.pi / 2, 0.0]):
        R = planarpose.rodrigues(rvec)
        view = camera.project_points(points, *compose(R, [0.0, 0.0, 3.0 * radius], np.eye(3), -centre))
        # How open the view is: the determinant of the image points' covariance (0 edge-on).
        area = float(np.linalg.det(np.cov(view.T)))
        if area > best_area:
            best, best_area = view, area
    assert best is not None  # finite corners in front of the camera: every area is >= 0 > -1
    return best


@dataclass
class DiamondSpec:
    """A ChArUco diamond: 3×3 chessboard squares of ``square_length`` with 4 markers of
    ``marker_length`` in the white squares. ``ids``: the four marker ids of the one diamond
    wanted (in OpenCV's order), or None for every diamond found. A diamond's pose is that of
    its centre square, in solve_square's frame (corners in ArUco order, side ``square_length``)."""

    square_length: float
    marker_length: float
    dictionary: str = "DICT_6X6_250"
    ids: tuple[int, int, int, int] | None = None
    kind: str = field(default="diamond", init=False)
    _cv: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        self.square_length = positive_finite(self.square_length, "square_length")
        self.marker_length = positive_finite(self.marker_length, "marker_length")
        if not self.square_length > self.marker_length:
            raise planarpose.PlanarPoseError(
                f"diamonds need square_length > marker_length, got {self.square_length:g} and {self.marker_length:g}"
            )
        self.dictionary = text(self.dictionary, "dictionary")
        if self.ids is not None:
            if not isinstance(self.ids, (list, tuple)) or len(self.ids) != 4:
                raise planarpose.PlanarPoseError(f"diamond ids must be 4 marker ids, got {self.ids!r}")
            id0, id1, id2, id3 = (integer(v, "diamond id", 0, 1_000_000) for v in self.ids)
            self.ids = (id0, id1, id2, id3)

    def to_dict(self) -> dict:
        return {
            "type": "diamond",
            "square_length": self.square_length,
            "marker_length": self.marker_length,
            "dictionary": self.dictionary,
            "ids": None if self.ids is None else list(self.ids),
        }

    def cv_board(self, dictionary: Any = None) -> cv2.aruco.CharucoBoard:
        """The 3×3 ChArUco board OpenCV's diamond detector needs (built once)."""
        if self._cv is None:
            d = get_dictionary(dictionary if dictionary is not None else self.dictionary)
            capacity = int(d.bytesList.shape[0])
            if self.ids is not None and max(self.ids) >= capacity:
                raise planarpose.PlanarPoseError(
                    f"diamond id {max(self.ids)} is not in the dictionary, which has {capacity} markers"
                )
            ids = np.arange(4, dtype=np.int32) if self.ids is None else np.array(self.ids, dtype=np.int32)
            self._cv = cv2.aruco.CharucoBoard((3, 3), self.square_length, self.marker_length, d, ids)
        return self._cv

    def diamond_in_board(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) of the diamond's frame (its centre square, as solve_square poses it) in the frame
        of the 3×3 ChArUco board (origin at the top-left of the outer squares)."""
        s = self.square_length
        centre_square = np.array([[s, s, 0.0], [2 * s, s, 0.0], [2 * s, 2 * s, 0.0], [s, 2 * s, 0.0]])
        return _square_in_board(centre_square, s)


def parse_board(spec: Any, dictionary: str | None = None) -> BoardSpec | LayoutBoard | DiamondSpec:
    """A board from a BoardSpec, LayoutBoard or DiamondSpec, a dict, a JSON/YAML file or a
    parameter string (``grid:…``, ``charuco:…``, ``diamond:…``)."""
    if isinstance(spec, (BoardSpec, LayoutBoard, DiamondSpec)):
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
    dict_name = dictionary or "DICT_6X6_250"
    m = re.fullmatch(r"\s*diamond\s*:([^:]+):([^:]+)(?::([^:]*))?\s*", s)
    if m is not None:
        square, marker = (_length(v, f"board {s!r}") for v in m.groups()[:2])
        ids: tuple[int, int, int, int] | None = None
        if m.group(3) is not None:
            fields = [v.strip() for v in m.group(3).split(",")]
            if len(fields) != 4 or not all(v.isdigit() for v in fields):
                raise planarpose.PlanarPoseError(f"board {s!r}: the diamond ids must be 4 whole numbers a,b,c,d")
            id0, id1, id2, id3 = (int(v) for v in fields)
            ids = (id0, id1, id2, id3)
        return DiamondSpec(square, marker, dictionary=dict_name, ids=ids)
    m = re.fullmatch(
        r"\s*(grid|charuco)\s*:\s*([0-9]{1,6})\s*[xX]\s*([0-9]{1,6})\s*:([^:]+):([^:]+)(?::([^:]*))?\s*", s
    )
    if m is None:
        raise planarpose.PlanarPoseError(
            f"cannot parse board {s!r}: give a JSON/YAML file, 'grid:5x7:0.04:0.01[:first_id]', "
            "'charuco:5x7:0.04:0.02[:legacy]' or 'diamond:0.04:0.024[:id0,id1,id2,id3]'"
        )
    kind, nx, ny, a, b, extra = m.groups()
    first, second = (_length(v, f"board {s!r}") for v in (a, b))
    size = (int(nx), int(ny))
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
_LAYOUT_KEYS = {"type", "kind", "dictionary", "marker_length", "markers"}
_DIAMOND_KEYS = {"type", "kind", "dictionary", "square_length", "marker_length", "ids"}


def _board_from_dict(d: dict, dictionary: str | None) -> BoardSpec | LayoutBoard | DiamondSpec:
    d = {str(k).lower(): v for k, v in d.items()}
    kind = d.get("type", d.get("kind"))
    if kind is None:
        raise planarpose.PlanarPoseError("board description needs type: grid, charuco, layout or diamond")
    kind = text(kind, "board type").lower()
    known = {"layout": _LAYOUT_KEYS, "diamond": _DIAMOND_KEYS}.get(kind, _BOARD_KEYS)
    unknown = sorted(set(d) - known)
    if unknown:
        raise planarpose.PlanarPoseError(f"unknown board entry {unknown[0]!r} (known: {', '.join(sorted(known))})")
    dict_name = d.get("dictionary")
    if dict_name is None:
        dict_name = dictionary or "DICT_6X6_250"
    if kind == "layout":
        return LayoutBoard(
            _layout_markers(d.get("markers")), dictionary=dict_name, marker_length=d.get("marker_length")
        )
    if kind == "diamond":
        for key in ("square_length", "marker_length"):
            if key not in d:
                raise planarpose.PlanarPoseError(f"diamond description is missing {key!r}")
        return DiamondSpec(d["square_length"], d["marker_length"], dictionary=dict_name, ids=d.get("ids"))
    size = d.get("size")
    if size is None:
        keys = ("squares_x", "squares_y") if kind == "charuco" else ("markers_x", "markers_y")
        if keys[0] not in d or keys[1] not in d:
            raise planarpose.PlanarPoseError(f"board description needs size: [x, y] (or {keys[0]}, {keys[1]})")
        size = [d[keys[0]], d[keys[1]]]
    if not isinstance(size, (list, tuple)) or len(size) != 2:
        raise planarpose.PlanarPoseError(f"board size must be [x, y], got {size!r}")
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
    raise planarpose.PlanarPoseError(f"board type must be grid, charuco, layout or diamond, not {kind!r}")


def _layout_markers(markers: Any) -> dict:
    """The ``markers`` entry of a layout: {id: corners} or [{id: …, corners: …}, …]."""
    if isinstance(markers, dict):
        return markers
    if isinstance(markers, list):
        out: dict = {}
        for k, entry in enumerate(markers):
            if not isinstance(entry, dict) or set(entry) != {"id", "corners"}:
                raise planarpose.PlanarPoseError(f"markers[{k}] must be a mapping with id and corners")
            marker_id = _marker_id(entry["id"])
            if marker_id in out:
                raise planarpose.PlanarPoseError(f"marker {marker_id} is given twice")
            out[marker_id] = entry["corners"]
        return out
    raise planarpose.PlanarPoseError("a layout board needs markers: a mapping of marker id -> 4 corners (or a list)")
