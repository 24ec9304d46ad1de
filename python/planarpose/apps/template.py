"""Pose of a textured planar template from keypoint matches (§5.1).

OpenCV finds SIFT keypoints in the template and in each image and keeps Lowe's ratio-test
matches; planarpose finds the pose among them robustly (:func:`planarpose.solve_ransac`: LO-MSAC
around the 4-point homography + IPPE, the threshold on the reprojection error in pixels through
the camera model, matches drawn best ratio first), then gives the pose of the template from the
inlier correspondences (both IPPE+HO candidates, and the refined pose).

Template frame: origin at the template image's top-left corner, x right, y down, z into the
template; a template pixel centre (x, y) lies at ((x + ½)·W/w, (y + ½)·H/h, 0) for a template
image of w×h pixels printed W×H (in the user's unit, which the translations come out in).

The §5.1 protocol (:func:`window_errors`): the gold standard is the refined pose from all inliers;
for every inlier (or a seeded sample of them) and every radius r, the inliers within r of it on
the template (at least 4, i.e. 3 neighbours, as in the paper) are solved by each method and
scored against the gold standard.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import planarpose

from ._opencv import cv2
from .geometry import CandidateRecord, as_camera, candidates_of
from .media import InputError, check_image, to_gray
from .outputs import REFINED_POSE_COLUMNS, refined_pose_cells
from .protocol import PAPER_METHODS, check_methods, score_methods
from .validation import flag, integer, positive_finite

#: Window radii as fractions of the template width: the paper's 5.22 … 41.1 mm on a 120 mm wide
#: surface.
DEFAULT_RADIUS_FRACTIONS = (0.0435, 0.087, 0.174, 0.2175, 0.3425)


@dataclass
class TemplateRecord:
    """Pose of the template in one image."""

    source: str
    frame: int | None
    template_size: tuple[float, float]
    n_image_keypoints: int
    n_matches: int  # ratio-test matches (one per image point)
    n_inliers: int  # of them, the robust pose's inliers
    homography: np.ndarray  # (3, 3) template pixels -> image pixels, fitted to the inliers
    candidates: list[CandidateRecord]
    ambiguity: float
    refined: CandidateRecord | None
    object_points: np.ndarray  # (n_inliers, 3) template-frame points
    image_points: np.ndarray  # (n_inliers, 2) pixels
    windows: list[dict] = field(default_factory=list)
    inlier_ratio: float = float("nan")  # n_inliers / n_matches
    iterations: int = 0  # minimal samples the robust estimator drew

    @property
    def pose(self) -> CandidateRecord:
        return self.refined or self.candidates[0]


#: Columns of the template CSV, one row per image in input order: the final (refined) pose,
#: the IPPE+HO pose it started from, RMS errors in pixels.
CSV_FIELDS = ["source", "frame", "matches", "inliers"] + REFINED_POSE_COLUMNS


def csv_rows(record: dict) -> list[dict]:
    """The CSV row of a template record in its JSON form."""
    return [
        {
            "source": record["source"],
            "frame": record["frame"],
            "matches": record["n_matches"],
            "inliers": record["n_inliers"],
            **refined_pose_cells(record),
        }
    ]


class TemplateMatcher:
    """SIFT features of one template, matched against many images (thread-safe).

    ``ratio``: Lowe's ratio test threshold. ``ransac_threshold``: inlier threshold of the robust
    pose, reprojection error in image pixels (the paper's RANSAC used 5). ``min_inliers``: fewer
    inliers → "template not found". ``max_features``: cap on SIFT keypoints per image (0 = no
    cap). ``seed``: the robust estimator's seed.
    """

    def __init__(
        self,
        template: np.ndarray,
        template_size: Sequence[float],
        camera: Any,
        *,
        ratio: float = 0.75,
        ransac_threshold: float = 5.0,
        min_inliers: int = 12,
        refine: bool = True,
        max_features: int = 0,
        seed: int = 0,
    ):
        template = check_image(template, "template")
        self.camera = as_camera(camera)
        if not isinstance(template_size, (tuple, list)) or len(template_size) != 2:
            raise planarpose.PlanarPoseError(f"template size must be (width, height), got {template_size!r}")
        W, H = (positive_finite(v, f"template {name}") for v, name in zip(template_size, ("width", "height")))
        self.template_size = (W, H)
        self.ratio = positive_finite(ratio, "ratio")
        if self.ratio > 1:
            raise planarpose.PlanarPoseError(f"Lowe's ratio must be in (0, 1], got {self.ratio:g}")
        self.ransac_threshold = positive_finite(ransac_threshold, "RANSAC threshold (px)")
        self.min_inliers = integer(min_inliers, "min_inliers", 4, 1_000_000)
        self.refine = flag(refine, "refine")
        self.max_features = integer(max_features, "max_features", 0, 10_000_000)
        self.seed = integer(seed, "seed", 0, 2**31 - 1)
        self._local = threading.local()
        gray = to_gray(template)
        self.template_shape = gray.shape
        kps, desc = self._sift().detectAndCompute(gray, None)
        if desc is None or len(kps) < 4:
            raise InputError("template: too few SIFT keypoints (is it textured?)")
        self.t_pts = np.array([k.pt for k in kps], dtype=float)
        self.t_desc = desc
        h, w = gray.shape
        self.scale = np.array([W / w, H / h])

    def _sift(self):
        s = getattr(self._local, "sift", None)
        if s is None:
            s = cv2.SIFT_create(nfeatures=self.max_features)
            self._local.sift = s
        return s

    def to_object(self, template_px: np.ndarray) -> np.ndarray:
        """Template pixel centres → template-frame points (N, 3)."""
        xy = (np.asarray(template_px, float).reshape(-1, 2) + 0.5) * self.scale
        return np.c_[xy, np.zeros(len(xy))]

    def outline(self) -> np.ndarray:
        W, H = self.template_size
        return np.array([[0, 0, 0], [W, 0, 0], [W, H, 0], [0, H, 0]], float)

    def match(self, image: np.ndarray, source: str = "<image>") -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """(template px (n, 2), image px (n, 2), quality (n,), image keypoints) of the ratio-test
        matches, one per image point; quality = 1 − d₁/d₂, higher for a more distinctive match.
        Raises :class:`InputError` when there are too few."""
        gray = to_gray(check_image(image, source))
        kps, desc = self._sift().detectAndCompute(gray, None)
        n_kp = 0 if kps is None else len(kps)
        if desc is None or n_kp < 4:
            raise InputError(f"{source}: too few SIFT keypoints ({n_kp}); template not found")
        knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(self.t_desc, desc, k=2)
        good = [m for m in knn if len(m) == 2 and m[0].distance < self.ratio * m[1].distance]
        src = self.t_pts[[m[0].queryIdx for m in good]].reshape(-1, 2)
        dst = np.array([kps[m[0].trainIdx].pt for m in good], dtype=float).reshape(-1, 2)
        quality = np.array([1.0 - m[0].distance / max(m[1].distance, 1e-12) for m in good])
        # One template keypoint per image point (duplicates bias the pose): the best match kept.
        order = np.argsort(-quality, kind="stable")
        _, first = np.unique(np.round(dst[order], 3), axis=0, return_index=True)
        keep = np.sort(order[first])
        if len(keep) < self.min_inliers:
            raise InputError(f"{source}: only {len(keep)} ratio-test matches; template not found")
        return src[keep], dst[keep], quality[keep], n_kp

    def pose(self, image: np.ndarray, source: str = "<image>", frame: int | None = None) -> TemplateRecord:
        t_px, img_px, quality, n_kp = self.match(image, source)
        obj = self.to_object(t_px)
        try:
            robust = planarpose.solve_ransac(
                obj,
                img_px,
                self.camera,
                threshold=self.ransac_threshold,
                seed=self.seed,
                quality=quality,
                refine=False,
                min_inliers=self.min_inliers,
            )
        except planarpose.NoConsensusError as e:
            raise InputError(f"{source}: {e}; template not found") from None
        inl = robust.inliers
        obj, img_in = obj[inl], img_px[inl]
        # The candidates: IPPE+HO on the inliers (the robust estimator's final model).
        cands = candidates_of(robust)
        refined = None
        if self.refine:
            refined = CandidateRecord.from_candidate(planarpose.solve(obj, img_in, self.camera, refine=True).best)
        return TemplateRecord(
            source,
            frame,
            self.template_size,
            n_kp,
            len(img_px),
            robust.num_inliers,
            planarpose.homography(t_px[inl], img_in),
            cands,
            robust.ambiguity,
            refined,
            obj,
            img_in,
            inlier_ratio=robust.inlier_ratio,
            iterations=robust.iterations,
        )


def template_pose(
    template: np.ndarray,
    image: np.ndarray,
    camera: Any,
    template_size: Sequence[float],
    *,
    ratio: float = 0.75,
    ransac_threshold: float = 5.0,
    refine: bool = True,
    min_inliers: int = 12,
) -> TemplateRecord:
    """Pose of ``template`` (printed ``template_size`` = (W, H)) in ``image``; see TemplateMatcher."""
    return TemplateMatcher(
        template,
        template_size,
        camera,
        ratio=ratio,
        ransac_threshold=ransac_threshold,
        refine=refine,
        min_inliers=min_inliers,
    ).pose(image)


def default_radii(template_size: Sequence[float]) -> list[float]:
    return [float(template_size[0]) * f for f in DEFAULT_RADIUS_FRACTIONS]


def window_errors(
    object_points: np.ndarray,
    image_points: np.ndarray,
    camera: Any,
    radii: Sequence[float],
    *,
    methods: Sequence[str] = PAPER_METHODS,
    gold: CandidateRecord | None = None,
    max_centres: int | None = 200,
    seed: int = 0,
    source: str = "",
) -> list[dict]:
    """§5.1: circular sub-windows of the template. One row per (centre, radius, method):
    source, r, centre, n, method, rotation_deg, translation_pct (None when the method fails).

    ``max_centres``: a seeded random subset of window centres (None: every inlier)."""
    cam = as_camera(camera)
    obj = np.asarray(object_points, float).reshape(-1, 3)
    img = np.asarray(image_points, float).reshape(-1, 2)
    if gold is None:
        gold = CandidateRecord.from_candidate(planarpose.solve(obj, img, cam, refine=True).best)
    methods = check_methods(methods)
    radii = [positive_finite(r, "window radius") for r in radii]
    centres = np.arange(len(obj))
    if max_centres is not None:
        max_centres = integer(max_centres, "max_centres", 1)
    if max_centres is not None and len(centres) > max_centres:
        centres = np.sort(np.random.default_rng(seed).choice(centres, max_centres, replace=False))
    # Distances from the sampled centres only: (centres, n), not (n, n), for large inlier sets.
    d = np.linalg.norm(obj[centres, None, :2] - obj[None, :, :2], axis=2)
    out = []
    for r in radii:
        for row, c in enumerate(centres):
            idx = np.flatnonzero(d[row] <= r)
            if len(idx) < 4:
                continue
            res = score_methods(methods, obj[idx], img[idx], cam, gold)
            for meth, e in res.items():
                out.append(
                    {
                        "source": source,
                        "r": float(r),
                        "centre": int(c),
                        "n": len(idx),
                        "method": meth,
                        "rotation_deg": None if e is None else e["rotation_deg"],
                        "translation_pct": None if e is None else e["translation_pct"],
                    }
                )
    return out
