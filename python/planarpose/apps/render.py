"""Synthetic images of planar marker scenes with a known camera and pose (no downloaded data).

Marker images come from ``cv2.aruco.generateImageMarker``; they are pasted at exact pixel
positions into a texture, and the texture is warped with the exact plane-to-image homography
``K·[r1 r2 t]`` into the image. Rendering is supersampled (default 4×, then area-averaged) for
sub-pixel-exact geometry, then mildly blurred and noised with a seeded generator. Optionally the
geometry itself is jittered (``corner_noise_px``: the images of chosen plane points move by a
seeded Gaussian, sub-pixel, and the warp follows them) and motion-blurred (the average of the
warps over the exposure).

Video with ground truth: :class:`Motion` (constant angular and linear velocity, then an abrupt
stop) and :func:`moving_marker_frames`, a marker moving along it, frame by frame.

Plane frame: OpenCV's board frame (x right, y down, z into the plane); the scene is seen from its
front when the plane's z axis points away from the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterator, Sequence

import numpy as np

import planarpose

from ._opencv import cv2
from .boards import BoardSpec, get_dictionary
from .geometry import compose


@dataclass
class PlanarScene:
    """A texture lying on the plane z = 0: its top-left pixel *edge* is at ``origin`` and each
    texture pixel is ``units_per_px`` wide."""

    texture: np.ndarray  # uint8 gray
    units_per_px: float
    origin: tuple[float, float] = (0.0, 0.0)

    def texture_to_plane(self) -> np.ndarray:
        """3×3 map from texture pixel-centre coordinates (x, y, 1) to plane (X, Y, 1)."""
        s = self.units_per_px
        ox, oy = self.origin
        return np.array([[s, 0, ox + 0.5 * s], [0, s, oy + 0.5 * s], [0, 0, 1.0]])


def markers_scene(
    dictionary,
    placements: Sequence[tuple[int, float, float, float]],
    *,
    units_per_px: float,
    margin: float,
    extent: tuple[float, float] | None = None,
) -> PlanarScene:
    """White sheet with markers: ``placements`` = (id, x, y, side) — top-left corner (x, y) and
    side of each marker's black square, in plane units. ``margin``: white border around the
    markers' bounding box (plane units). Positions must fall on texture pixels."""
    d = get_dictionary(dictionary)
    xs = [p[1] for p in placements] + [p[1] + p[3] for p in placements]
    ys = [p[2] for p in placements] + [p[2] + p[3] for p in placements]
    x0, y0 = min(xs) - margin, min(ys) - margin
    x1, y1 = max(xs) + margin, max(ys) + margin
    if extent is not None:
        x1, y1 = max(x1, x0 + extent[0]), max(y1, y0 + extent[1])
    w = round((x1 - x0) / units_per_px)
    h = round((y1 - y0) / units_per_px)
    tex = np.full((h, w), 255, np.uint8)
    for mid, x, y, side in placements:
        n = side / units_per_px
        px, py = (x - x0) / units_per_px, (y - y0) / units_per_px
        if max(abs(n - round(n)), abs(px - round(px)), abs(py - round(py))) > 1e-3:
            raise ValueError("marker positions and sides must be whole texture pixels")
        n, px, py = round(n), round(px), round(py)
        tex[py : py + n, px : px + n] = cv2.aruco.generateImageMarker(d, int(mid), n, borderBits=1)
    return PlanarScene(tex, units_per_px, (x0, y0))


def board_scene(board: Any, *, px_per_marker: int = 120, margin_markers: float = 0.5) -> PlanarScene:
    """Texture of a board: a GridBoard (markers at their board positions), a ChArUco board or a
    ChArUco diamond (OpenCV's own drawing of it), with a white margin of ``margin_markers``
    marker sides. A ChArUco square must come out a whole number of texture pixels."""
    if board.kind == "grid":
        s = board.marker_length / px_per_marker
        places = []
        for mid, c in board.marker_corners().items():
            places.append((mid, float(c[:, 0].min()), float(c[:, 1].min()), board.marker_length))
        margin = round(margin_markers * px_per_marker) * s
        return markers_scene(board.dictionary, places, units_per_px=s, margin=margin)
    if board.kind not in ("charuco", "diamond"):
        raise ValueError(f"board_scene draws GridBoards, ChArUco boards and diamonds, not {board.kind} boards")
    cv_board = board.cv_board()
    nx, ny = cv_board.getChessboardSize()
    px_per_square = px_per_marker * board.square_length / board.marker_length
    if abs(px_per_square - round(px_per_square)) > 1e-6:
        raise ValueError("px_per_marker must make a ChArUco square a whole number of pixels")
    px_per_square = round(px_per_square)
    margin = round(margin_markers * px_per_marker)
    drawing = cv_board.generateImage((nx * px_per_square, ny * px_per_square), marginSize=0, borderBits=1)
    texture = np.pad(drawing, margin, constant_values=255)
    s = board.square_length / px_per_square
    return PlanarScene(texture, s, (-margin * s, -margin * s))


def render(
    scene: PlanarScene,
    K: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    size: tuple[int, int],
    *,
    supersample: int = 4,
    blur_sigma: float = 0.6,
    noise_sigma: float = 2.0,
    background: int = 90,
    rng: np.random.Generator | None = None,
    corner_noise_px: float = 0.0,
    noise_points: np.ndarray | None = None,
    exposure: Sequence[tuple[np.ndarray, np.ndarray]] | None = None,
) -> np.ndarray:
    """Gray uint8 image (h, w) = ``size`` (w, h) of the scene under pose (R, t) and intrinsics K
    (no lens distortion).

    ``corner_noise_px``: the images of ``noise_points`` ((k ≥ 4, 2) plane points; default the
    texture's corners) move by independent Gaussian offsets of this standard deviation (pixels,
    drawn from ``rng``) and the warp is the homography through the moved points: for a marker's
    own corners, its corners are rendered that far off their true places. ``exposure``: the poses
    (R, t) the scene passes through while the shutter is open; the image is the mean of their
    warps (motion blur), and (R, t) is only used without it."""
    w, h = int(size[0]), int(size[1])
    ss = int(supersample)
    rng = rng if rng is not None else np.random.default_rng(0)
    # Low-res pixel centre u ↔ high-res pixel centre ss·u + (ss − 1)/2.
    S = np.array([[ss, 0, (ss - 1) / 2.0], [0, ss, (ss - 1) / 2.0], [0, 0, 1.0]])
    poses = list(exposure) if exposure else [(R, t)]
    offsets = None
    if corner_noise_px > 0:
        if noise_points is None:
            th, tw = scene.texture.shape
            corners = np.array(
                [[-0.5, -0.5, 1.0], [tw - 0.5, -0.5, 1.0], [tw - 0.5, th - 0.5, 1.0], [-0.5, th - 0.5, 1.0]]
            )
            noise_points = (corners @ scene.texture_to_plane().T)[:, :2]
        noise_points = np.asarray(noise_points, float).reshape(-1, 2)
        offsets = rng.normal(0.0, corner_noise_px, noise_points.shape)
    camera = planarpose.Camera(K)
    acc = None
    for Rk, tk in poses:
        # The plane-to-image homography K·[r1 r2 t] of the z = 0 plane, only to warp the texture.
        P = np.asarray(K, float) @ np.c_[np.asarray(Rk, float)[:, :2], np.asarray(tk, float).reshape(3)]
        if offsets is not None:
            assert noise_points is not None  # set together with the offsets above
            moved = camera.project_points(noise_points, Rk, tk) + offsets
            P, _ = cv2.findHomography(noise_points, moved)
        Hm = S @ P @ scene.texture_to_plane()
        hi = cv2.warpPerspective(
            scene.texture,
            Hm,
            (w * ss, h * ss),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=int(background),
        ).astype(np.float32)
        acc = hi if acc is None else acc + hi
    assert acc is not None  # poses is never empty
    img = cv2.resize(acc / len(poses), (w, h), interpolation=cv2.INTER_AREA).astype(np.float64)
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def look_at_pose(
    distance: float,
    tilt_deg: float,
    tilt_axis_deg: float = 0.0,
    roll_deg: float = 0.0,
    centre: Sequence[float] = (0.0, 0.0, 0.0),
    offset: Sequence[float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Pose (R, t) of a plane whose point ``centre`` sits ``distance`` in front of the camera
    (shifted by ``offset`` in x, y), turned by ``roll_deg`` in its plane and tilted by
    ``tilt_deg`` about an in-image axis at ``tilt_axis_deg`` from the x axis (0° tilt =
    fronto-parallel)."""
    a = math.radians(tilt_axis_deg)
    axis = np.array([math.cos(a), math.sin(a), 0.0])
    R = planarpose.rodrigues(axis * math.radians(tilt_deg)) @ planarpose.rodrigues([0, 0, math.radians(roll_deg)])
    # X -> R·(X - centre) + (offset, distance): the centre lands at the given camera point.
    return compose(R, [offset[0], offset[1], distance], np.eye(3), -np.asarray(centre, float))


def marker_truth(board: BoardSpec, R: np.ndarray, t: np.ndarray) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Ground-truth poses, in solve_square's marker frame, of every marker of a board at (R, t)."""
    return {mid: board.marker_pose(mid, R, t) for mid in board.marker_corners()}


def corner_truth(board: BoardSpec, R, t, K) -> dict[int, np.ndarray]:
    """Ground-truth image corners (4, 2) of every marker (K: a 3x3 matrix or a planarpose.Camera)."""
    camera = K if isinstance(K, planarpose.Camera) else planarpose.Camera(K)
    return {mid: camera.project_points(c, R, t) for mid, c in board.marker_corners().items()}


@dataclass
class Motion:
    """A pose moving at constant velocity, then (from ``stop`` seconds) at rest:
    ``R(τ) = exp([ω·min(τ, stop)]ₓ)·R0``, ``t(τ) = t0 + v·min(τ, stop)`` — the object turns at
    ``angular_velocity`` ω (rad/s, camera frame, about its own origin) while its origin moves at
    ``velocity`` v (units/s): the constant-velocity model of :class:`planarpose.PoseFilter`."""

    R0: np.ndarray
    t0: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    stop: float = math.inf

    def pose(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        tau = min(float(time), self.stop)
        R = planarpose.rodrigues(np.asarray(self.angular_velocity, float) * tau) @ np.asarray(self.R0, float)
        return R, np.asarray(self.t0, float) + np.asarray(self.velocity, float) * tau


def moving_marker_frames(
    motion: Motion,
    frames: int,
    K: np.ndarray,
    *,
    fps: float = 30.0,
    marker_length: float = 0.05,
    marker_id: int = 0,
    dictionary: Any = "DICT_6X6_250",
    size: tuple[int, int] = (640, 480),
    corner_noise_px: float = 0.0,
    noise_sigma: float = 2.0,
    blur_sigma: float = 0.6,
    exposure: float = 0.0,
    exposure_samples: int = 5,
    supersample: int = 4,
    seed: int = 0,
) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """Frames ``(index, image, R, t)`` of one marker whose own frame (as :func:`planarpose.solve_square`
    gives it) follows ``motion``, sampled at ``fps``; (R, t) is its true pose at the frame's time.

    ``corner_noise_px``: the marker's corners are rendered off their true places by a seeded
    Gaussian of this standard deviation per frame (sub-pixel detection noise with a known level).
    ``exposure``: the fraction of the frame time the shutter is open; > 0 blurs the motion over
    ``exposure_samples`` poses centred on the frame's time."""
    board = BoardSpec(
        "grid",
        (1, 1),
        marker_length=marker_length,
        separation=marker_length / 5,
        dictionary=dictionary,
        first_id=marker_id,
    )
    scene = board_scene(board, px_per_marker=160, margin_markers=0.4)
    # The board pose that puts the marker at a given pose: X_m = R_bm·X_b' ... inverted.
    R_bm, t_bm = board.marker_in_board(marker_id)
    to_board = (R_bm.T, -R_bm.T @ t_bm)
    corners = board.marker_corners()[marker_id][:, :2]
    rng = np.random.default_rng(seed)
    for f in range(int(frames)):
        time = f / fps
        R, t = motion.pose(time)
        board_pose = compose(R, t, *to_board)
        blur = None
        if exposure > 0:
            times = time + exposure / fps * (np.linspace(0, 1, int(exposure_samples)) - 0.5)
            blur = [compose(*motion.pose(s), *to_board) for s in times]
        image = render(
            scene,
            K,
            *board_pose,
            size,
            supersample=supersample,
            blur_sigma=blur_sigma,
            noise_sigma=noise_sigma,
            rng=rng,
            corner_noise_px=corner_noise_px,
            noise_points=corners,
            exposure=blur,
        )
        yield f, image, R, t
