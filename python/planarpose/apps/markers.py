"""Square fiducial markers (ArUco, ArUco MIP, AprilTag families via OpenCV), boards and ChArUco
diamonds: §5.3.

OpenCV finds the markers and refines their corners (``CORNER_REFINE_SUBPIX`` by default);
every pose comes from planarpose:

* each marker: both IPPE candidates from its four corners (``solve_square_batch``), with their
  RMS reprojection errors and the ambiguity rms2/rms1; optionally the refined best pose;
* with a board (GridBoard, ChArUco or any layout, :mod:`~planarpose.apps.boards`): the board
  pose from its detected markers with wrong ones rejected (a consensus over the markers' IPPE
  poses, :mod:`~planarpose.apps.fusion`), then from the inliers' corners (and, for ChArUco,
  the chessboard corners OpenCV interpolates from the inlier markers) solved together and
  refined; every marker's RMS residual under that pose and its inlier flag; and every marker's
  error against that pose, as in the paper's §5.3 protocol (the board pose is the gold
  standard, each marker's single-marker pose is compared with it: rotation error, translation
  error and depth error of the marker centre);
* with a diamond: every ChArUco diamond OpenCV finds (``CharucoDetector.detectDiamonds``), both
  IPPE candidates of its centre square.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import planarpose

from ._opencv import cv2
from .boards import BoardSpec, DiamondSpec, LayoutBoard, get_dictionary, parse_board
from .fusion import fit_board, marker_consensus
from .geometry import CandidateRecord, as_camera, batch_candidates, candidates_of, pose_error
from .media import InputError, check_image, to_gray
from .outputs import vector_cells, vector_columns
from .validation import flag, positive_finite

REFINE_METHODS = {
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "none": cv2.aruco.CORNER_REFINE_NONE,
}


@dataclass
class MarkerRecord:
    """One detected marker: corners (4, 2) in ArUco order, both IPPE candidates best first,
    ambiguity = rms2/rms1, the refined pose (if asked); with a board, its RMS residual under the
    board pose (pixels), whether the board pose used it (``board_inlier``) and its error against
    the board pose."""

    id: int
    corners: np.ndarray
    candidates: list[CandidateRecord]
    ambiguity: float
    refined: CandidateRecord | None = None
    in_board: bool = False
    board_rms: float | None = None
    board_inlier: bool | None = None
    board_error: dict | None = None
    error: str | None = None

    @property
    def best(self) -> CandidateRecord | None:
        return self.candidates[0] if self.candidates else None


@dataclass
class BoardRecord:
    """The board pose from its inlier markers: the IPPE candidates (start) and the refined
    ``pose``, the inlier ids, the ids rejected as outliers (their corners disagree with the
    others' by more than ``inlier_bound_px``, RMS in pixels), the points used."""

    kind: str
    marker_ids: list[int]
    rejected_ids: list[int]
    n_points: int
    charuco_corners: int
    initial: list[CandidateRecord]
    pose: CandidateRecord
    ambiguity: float
    inlier_bound_px: float = float("nan")


@dataclass
class DiamondRecord:
    """One ChArUco diamond: its four marker ids (OpenCV's order), the corners (4, 2) of its
    centre square in ArUco order, both IPPE candidates of that square (side ``square_length``)
    best first, ambiguity rms2/rms1, the refined pose (if asked)."""

    ids: list[int]
    corners: np.ndarray
    candidates: list[CandidateRecord]
    ambiguity: float
    refined: CandidateRecord | None = None


@dataclass
class MarkerImageRecord:
    """Everything found in one image or video frame."""

    source: str
    frame: int | None
    image_size: tuple[int, int]
    dictionary: str
    marker_length: float
    markers: list[MarkerRecord] = field(default_factory=list)
    board: BoardRecord | None = None
    diamonds: list[DiamondRecord] | None = None
    status: str = "ok"


def _candidate_columns(k: int) -> list[str]:
    return vector_columns(f"rvec{k}") + vector_columns(f"t{k}") + [f"rms{k}", f"in_front{k}"]


#: Columns of the markers CSV: one row per marker, in image order then marker id order;
#: candidate 0 is the best RMS, 1 the other branch; board_* when a board is given (the marker's
#: RMS residual under the board pose in pixels and whether the board pose used it; rotation in
#: degrees, translation in % of the distance, depth error in board units). Diamonds get one row
#: each after the markers, ``id`` holding their four marker ids as ``a_b_c_d``.
CSV_FIELDS = (
    ["source", "frame", "id", "ambiguity"]
    + _candidate_columns(0)
    + _candidate_columns(1)
    + [
        "board_rms_px",
        "board_inlier",
        "board_rotation_deg",
        "board_translation_pct",
        "board_depth_error",
        "branch_correct",
    ]
)


def _candidate_cells(row: dict, candidates: list) -> None:
    for k in range(2):
        c = candidates[k] if k < len(candidates) else {}
        row.update(vector_cells(f"rvec{k}", c.get("rvec")))
        row.update(vector_cells(f"t{k}", c.get("t")))
        row.update({f"rms{k}": c.get("rms"), f"in_front{k}": c.get("in_front")})


def csv_rows(record: dict) -> list[dict]:
    """CSV rows (one per marker, then one per diamond) of a marker image record in its JSON form."""
    rows = []
    for m in record.get("markers", []):
        row = {"source": record["source"], "frame": record["frame"], "id": m["id"], "ambiguity": m["ambiguity"]}
        _candidate_cells(row, m["candidates"])
        err = m.get("board_error") or {}
        row.update(
            {
                "board_rms_px": m.get("board_rms"),
                "board_inlier": m.get("board_inlier"),
                "board_rotation_deg": err.get("rotation_deg"),
                "board_translation_pct": err.get("translation_pct"),
                "board_depth_error": err.get("depth_error"),
                "branch_correct": err.get("branch_correct"),
            }
        )
        rows.append(row)
    for d in record.get("diamonds") or []:
        row = dict.fromkeys(CSV_FIELDS)
        row.update(
            {
                "source": record["source"],
                "frame": record["frame"],
                "id": "_".join(str(i) for i in d["ids"]),
                "ambiguity": d["ambiguity"],
            }
        )
        _candidate_cells(row, d["candidates"])
        rows.append(row)
    return rows


class MarkerDetector:
    """Detection + pose of square markers; reusable over many images and threads.

    ``dictionary``: a name such as ``DICT_6X6_250`` / ``DICT_APRILTAG_36h11``, a dictionary file
    or a cv2 Dictionary. ``marker_length``: side of the black square, in the unit wanted for the
    translations (taken from the board when a board is given; a layout board's markers are posed
    with their own sides). ``board``: a GridBoard, ChArUco or layout board, or a ChArUco diamond
    (anything :func:`~planarpose.apps.boards.parse_board` reads). ``refine``: also the refined
    pose of each marker. ``corner_refinement``: subpix (default), contour, apriltag or none.
    ``reject_px``: a board's markers agree with a board pose when the RMS of their corners'
    reprojection errors is at most this many pixels (see :mod:`~planarpose.apps.fusion`).
    ``covariance``: both candidates of every marker refined to the maximum-likelihood pose, each
    with its (6, 6) covariance over (rvec, t) for corner noise ``sigma_px`` (pixels, required:
    four corners are too few to estimate it); the board pose too.
    """

    def __init__(
        self,
        camera: Any,
        dictionary: Any = "DICT_6X6_250",
        marker_length: float | None = None,
        board: Any = None,
        *,
        refine: bool = False,
        corner_refinement: str = "subpix",
        detector_params: cv2.aruco.DetectorParameters | None = None,
        reject_px: float = 3.0,
        covariance: bool = False,
        sigma_px: float | None = None,
    ):
        self.camera = as_camera(camera)
        self.board: BoardSpec | LayoutBoard | None = None
        self.diamond: DiamondSpec | None = None
        if board is not None:
            spec = parse_board(board, dictionary if isinstance(dictionary, str) else None)
            if isinstance(spec, DiamondSpec):
                self.diamond = spec
            else:
                self.board = spec
            dictionary = spec.dictionary
            marker_length = spec.marker_length
        if marker_length is None:
            raise planarpose.PlanarPoseError(
                "marker_length is needed (the side of a marker's black square), or a board"
            )
        marker_length = positive_finite(marker_length, "marker_length")
        self.dictionary_name = dictionary if isinstance(dictionary, str) else "custom"
        self.dictionary = get_dictionary(dictionary)
        for target in (self.board, self.diamond):
            if target is not None:
                target.cv_board(self.dictionary)
        self.marker_length = float(marker_length)
        self.refine = refine
        self.reject_px = positive_finite(reject_px, "reject_px")
        self.covariance = flag(covariance, "covariance")
        self.sigma_px = None if sigma_px is None else positive_finite(sigma_px, "sigma_px")
        if self.covariance and self.sigma_px is None:
            raise planarpose.PlanarPoseError(
                "covariance=True needs sigma_px (the corner noise, pixels): four corners are too few to estimate it"
            )
        if corner_refinement not in REFINE_METHODS:
            raise planarpose.PlanarPoseError(f"corner refinement must be one of {', '.join(REFINE_METHODS)}")
        if detector_params is None:
            detector_params = cv2.aruco.DetectorParameters()
            detector_params.cornerRefinementMethod = REFINE_METHODS[corner_refinement]
        self.params = detector_params
        self._local = threading.local()

    # One OpenCV detector per thread.
    def _detector(self) -> cv2.aruco.ArucoDetector:
        det = getattr(self._local, "det", None)
        if det is None:
            det = cv2.aruco.ArucoDetector(self.dictionary, self.params)
            self._local.det = det
        return det

    def _charuco(self, spec: BoardSpec | DiamondSpec) -> cv2.aruco.CharucoDetector:
        det = getattr(self._local, "charuco", None)
        if det is None:
            det = cv2.aruco.CharucoDetector(spec.cv_board(self.dictionary))
            self._local.charuco = det
        return det

    def detect(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Marker corners (M, 4, 2) float64 and ids (M,) int, sorted by id (detection only)."""
        gray = to_gray(check_image(image))
        corners, ids, _ = self._detector().detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return np.zeros((0, 4, 2)), np.zeros(0, dtype=int)
        c = np.asarray(corners, dtype=float).reshape(-1, 4, 2)
        i = np.asarray(ids).ravel().astype(int)
        order = np.lexsort((c[:, 0, 0], i))
        return c[order], i[order]

    def marker_side(self, marker_id: int) -> float:
        """The side a marker is posed with: its board's (a layout's markers may differ), else
        ``marker_length``."""
        if self.board is not None and int(marker_id) in self.board.marker_corners():
            return self.board.marker_side(marker_id)
        return self.marker_length

    def poses(self, corners: np.ndarray, ids: np.ndarray) -> list[MarkerRecord]:
        """Both IPPE candidates of every marker (and the refined pose when ``refine``)."""
        if len(ids) == 0:
            return []
        sides = np.array([self.marker_side(i) for i in ids])
        records: list[MarkerRecord | None] = [None] * len(ids)
        for side in np.unique(sides):
            members = np.flatnonzero(sides == side)
            batch = self._solve_squares(corners[members], float(side))
            for k, m in enumerate(members):
                records[m] = self._marker_record(int(ids[m]), corners[m], float(side), batch, k)
        filled = [r for r in records if r is not None]
        assert len(filled) == len(ids)  # every marker belongs to the group of its side
        return filled

    def _solve_squares(self, corners: np.ndarray, side: float) -> planarpose.BatchSolution:
        """Both candidates of each marker; refined, with covariances, under ``covariance``."""
        if not self.covariance:
            return planarpose.solve_square_batch(corners, side, self.camera)
        return planarpose.solve_square_batch(
            corners, side, self.camera, refine=True, covariance=True, sigma_px=self.sigma_px
        )

    def _marker_record(self, marker_id, corners, side, batch, k) -> MarkerRecord:
        if not bool(batch.ok[k]):
            return MarkerRecord(marker_id, corners, [], float("nan"), error="pose failed (degenerate corners)")
        rec = MarkerRecord(marker_id, corners, batch_candidates(batch, k), float(batch.ambiguity[k]))
        if self.refine and self.covariance:
            rec.refined = rec.candidates[0]  # the candidates are refined already
        elif self.refine:
            try:
                sol = planarpose.solve_square(corners, side, self.camera, refine=True)
                rec.refined = CandidateRecord.from_candidate(sol.best)
            except planarpose.PlanarPoseError as e:
                rec.error = f"refinement failed: {e}"
        return rec

    def board_pose(self, image: np.ndarray | None, markers: Sequence[MarkerRecord]) -> BoardRecord | None:
        """Board pose from the detected markers of the board, wrong ones rejected (see
        :mod:`~planarpose.apps.fusion`), and each marker's residual, inlier flag and error
        against it (fills ``MarkerRecord.board_*``). None without a board marker."""
        if self.board is None:
            return None
        layout = self.board.marker_corners()
        for m in markers:
            m.in_board = m.id in layout
        used = [m for m in markers if m.in_board]
        if not used:
            return None
        board_corners = np.stack([layout[m.id] for m in used])
        image_corners = np.stack([np.asarray(m.corners, float) for m in used])
        consensus = marker_consensus(self.camera, board_corners, image_corners, self.reject_px)
        if consensus is None:
            return None
        inliers = consensus.inliers
        extra_obj, extra_img = self._charuco_points(image, [m for m, keep in zip(used, inliers) if keep])
        fit = fit_board(
            self.camera,
            board_corners,
            image_corners,
            inliers,
            self.reject_px,
            extra_obj,
            extra_img,
            covariance=self.covariance,
            sigma_px=self.sigma_px,
        )
        pose = CandidateRecord.from_candidate(fit.refined.best)
        for m, rms, keep in zip(used, fit.marker_rms, fit.marker_inliers):
            m.board_rms = float(rms)
            m.board_inlier = bool(keep)
            if m.candidates:
                m.board_error = self.marker_error(m, pose)
        return BoardRecord(
            self.board.kind,
            [m.id for m, keep in zip(used, fit.marker_inliers) if keep],
            sorted(m.id for m, keep in zip(used, fit.marker_inliers) if not keep),
            fit.n_points,
            int(np.count_nonzero(fit.point_inliers)),
            candidates_of(fit.initial),
            pose,
            fit.initial.ambiguity,
            fit.bound_px,
        )

    def _charuco_points(
        self, image: np.ndarray | None, inliers: Sequence[MarkerRecord]
    ) -> tuple[np.ndarray, np.ndarray]:
        """ChArUco's chessboard corners (board frame, pixels) interpolated by OpenCV from the
        inlier markers only; none for other boards or fewer than 4."""
        none = np.zeros((0, 3)), np.zeros((0, 2))
        if not isinstance(self.board, BoardSpec) or self.board.kind != "charuco" or image is None or not inliers:
            return none
        mc = [m.corners.reshape(1, 4, 2).astype(np.float32) for m in inliers]
        mi = np.array([[m.id] for m in inliers], dtype=np.int32)
        ch_corners, ch_ids, _, _ = self._charuco(self.board).detectBoard(to_gray(image), markerCorners=mc, markerIds=mi)
        if ch_ids is None or len(ch_ids) < 4:
            return none
        board_points = self.board.chessboard_corners()
        assert board_points is not None  # a charuco board
        return board_points[np.asarray(ch_ids).ravel()], np.asarray(ch_corners, float).reshape(-1, 2)

    def marker_error(self, marker: MarkerRecord, board_pose: CandidateRecord) -> dict:
        """Errors of a single-marker pose against the pose implied by the board (§5.3)."""
        if self.board is None:
            raise planarpose.PlanarPoseError("marker_error needs a MarkerDetector with a grid, charuco or layout board")
        R_ref, t_ref = self.board.marker_pose(marker.id, board_pose.R, board_pose.t)
        best = marker.candidates[0]
        err = pose_error(best.R, best.t, R_ref, t_ref)
        other = marker.candidates[1] if len(marker.candidates) > 1 else None
        if other is not None:
            alt = pose_error(other.R, other.t, R_ref, t_ref)
            err["alternative_rotation_deg"] = alt["rotation_deg"]
            err["branch_correct"] = err["rotation_deg"] <= alt["rotation_deg"]
        else:
            err["alternative_rotation_deg"] = float("nan")
            err["branch_correct"] = True
        if marker.refined is not None:
            ref = pose_error(marker.refined.R, marker.refined.t, R_ref, t_ref)
            err["refined_rotation_deg"] = ref["rotation_deg"]
            err["refined_translation_pct"] = ref["translation_pct"]
            err["refined_depth_error"] = ref["depth_error"]
        err["reference_R"] = R_ref
        err["reference_t"] = t_ref
        return err

    def diamonds(self, image: np.ndarray, corners: np.ndarray, ids: np.ndarray) -> list[DiamondRecord]:
        """Every ChArUco diamond of the markers found (those of ``ids`` only when the diamond
        specification names them), both IPPE candidates of each, in detection order."""
        if self.diamond is None or len(ids) == 0:
            return []
        mc = [c.reshape(1, 4, 2).astype(np.float32) for c in corners]
        mi = np.asarray(ids, dtype=np.int32).reshape(-1, 1)
        d_corners, d_ids, _, _ = self._charuco(self.diamond).detectDiamonds(
            to_gray(image), markerCorners=mc, markerIds=mi
        )
        if d_ids is None or len(d_ids) == 0:
            return []
        d_corners = np.asarray(d_corners, float).reshape(-1, 4, 2)
        d_ids = np.asarray(d_ids).reshape(-1, 4).astype(int)
        if self.diamond.ids is not None:
            keep = np.all(d_ids == np.array(self.diamond.ids), axis=1)
            d_corners, d_ids = d_corners[keep], d_ids[keep]
            if len(d_ids) == 0:
                return []
        side = self.diamond.square_length
        batch = self._solve_squares(d_corners, side)
        out = []
        for k in range(len(d_ids)):
            marker = self._marker_record(-1, d_corners[k], side, batch, k)
            out.append(
                DiamondRecord(d_ids[k].tolist(), d_corners[k], marker.candidates, marker.ambiguity, marker.refined)
            )
        return out

    def analyse(self, image: np.ndarray, source: str = "<image>", frame: int | None = None) -> MarkerImageRecord:
        """Detection, per-marker poses and (with a board) the board pose, or (with a diamond)
        the diamonds, of one image.

        Raises :class:`InputError` for an empty image and when no marker is found.
        """
        image = check_image(image, source)
        corners, ids = self.detect(image)
        rec = MarkerImageRecord(
            source, frame, (int(image.shape[1]), int(image.shape[0])), self.dictionary_name, self.marker_length
        )
        if len(ids) == 0:
            raise InputError(
                f"{source}{'' if frame is None else f' frame {frame}'}: no markers of {self.dictionary_name} found"
            )
        rec.markers = self.poses(corners, ids)
        if self.board is not None:
            rec.board = self.board_pose(image, rec.markers)
            if rec.board is None:
                rec.status = "no_board_markers"
        if self.diamond is not None:
            rec.diamonds = self.diamonds(image, corners, ids)
            if not rec.diamonds:
                rec.status = "no_diamonds"
        return rec


def detect_markers(
    image: np.ndarray,
    camera: Any,
    dictionary: Any = "DICT_6X6_250",
    marker_length: float | None = None,
    board: Any = None,
    *,
    refine: bool = False,
    corner_refinement: str = "subpix",
) -> list[MarkerRecord]:
    """Markers in one image with both IPPE candidates each; with ``board`` every record also
    carries its error against the board pose (use :func:`analyse_markers` to get that pose).
    Returns an empty list when no marker is found."""
    det = MarkerDetector(camera, dictionary, marker_length, board, refine=refine, corner_refinement=corner_refinement)
    image = check_image(image)
    markers = det.poses(*det.detect(image))
    if det.board is not None:
        det.board_pose(image, markers)
    return markers


def analyse_markers(
    image: np.ndarray,
    camera: Any,
    dictionary: Any = "DICT_6X6_250",
    marker_length: float | None = None,
    board: Any = None,
    *,
    refine: bool = False,
    source: str = "<image>",
    frame: int | None = None,
) -> MarkerImageRecord:
    """:meth:`MarkerDetector.analyse` in one call (markers, board pose, per-marker errors)."""
    return MarkerDetector(camera, dictionary, marker_length, board, refine=refine).analyse(image, source, frame)
