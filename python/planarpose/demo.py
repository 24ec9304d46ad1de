"""``planarpose demo``: the main job on embedded data.

Seeded synthetic scenes — an AR marker near and far, a checkerboard, keypoint matches on a
textured plane seen through a distorting lens — solved with planarpose and compared with the
ground truth for both homography methods; then planarpose timed against OpenCV's
SOLVEPNP_IPPE and SOLVEPNP_IPPE_SQUARE in the same run (when OpenCV is installed); then the
marker-board image pipeline (when OpenCV is installed).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, TextIO, Tuple

import numpy as np

from ._api import Camera, PlanarPoseError, rodrigues, rotation_angle, solve, solve_square, square_object_points

#: ``--quick``: scenes per configuration, and timing blocks (repeats, calls per block).
QUICK_TRIALS = 40
QUICK_TIMING = (3, 100)

#: The demo camera: 1280x720, f = 1000 px, with mild barrel distortion for the keypoint scene.
K = np.array([[1000.0, 0.0, 640.0], [0.0, 1000.0, 360.0], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT = 1280, 720
DIST = np.array([-0.12, 0.05, 0.0005, -0.0003, 0.0])


#: The demo camera without distortion (projection lives in the Rust core).
CAMERA = Camera(K, image_size=(WIDTH, HEIGHT))


def project(points: np.ndarray, R: np.ndarray, t: np.ndarray, dist: Optional[np.ndarray] = None) -> np.ndarray:
    """Pixels of (N, 3) object points under (R, t) through the demo camera (distorted or not)."""
    camera = CAMERA if dist is None else Camera(K, dist)
    return camera.project_points(points, R, t)


def random_pose(
    rng: np.random.Generator, depth: Tuple[float, float], max_tilt_deg: float
) -> Tuple[np.ndarray, np.ndarray]:
    """A target facing the camera: centre on a ray through a random pixel of the central 60 %
    of the image, tilted up to ``max_tilt_deg`` about a random in-plane axis, spun in-plane."""
    px = rng.uniform([0.2 * WIDTH, 0.2 * HEIGHT], [0.8 * WIDTH, 0.8 * HEIGHT])
    ray = np.linalg.solve(K, np.array([px[0], px[1], 1.0]))
    t = ray / ray[2] * rng.uniform(*depth)
    spin = rodrigues([0.0, 0.0, rng.uniform(0, 2 * np.pi)])
    a = rng.uniform(0, 2 * np.pi)
    tilt = rodrigues(np.array([np.cos(a), np.sin(a), 0.0]) * np.radians(rng.uniform(0, max_tilt_deg)))
    return tilt @ spin, t


def rotation_error_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(rotation_angle(Ra, Rb)))


@dataclass
class Scene:
    name: str
    object_points: PointSampler
    depth: Tuple[float, float]
    max_tilt_deg: float
    noise_px: float
    dist: Optional[np.ndarray]
    square: Optional[float] = None


#: Object points of a scene, drawn from the scene's generator.
PointSampler = Callable[[np.random.Generator], np.ndarray]

#: Per solver: rotation errors (deg), translation errors (%), right-branch flags, ambiguities.
SolverErrors = Tuple[List[float], List[float], List[bool], List[float]]


def _marker(side: float) -> PointSampler:
    pts = square_object_points(side)
    return lambda rng: pts


def _checkerboard(cols: int, rows: int, square: float) -> PointSampler:
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * square
    pts = np.hstack([g, np.zeros((len(g), 1))])
    return lambda rng: pts


def _keypoints(n: int, w: float, h: float) -> PointSampler:
    return lambda rng: np.hstack([rng.uniform([0, 0], [w, h], (n, 2)), np.zeros((n, 1))])


SCENES: List[Scene] = [
    Scene("AR marker 5 cm, near (0.2-0.5 m)", _marker(0.05), (0.2, 0.5), 70, 0.3, None, square=0.05),
    Scene("AR marker 5 cm, far (2-4 m)", _marker(0.05), (2.0, 4.0), 70, 0.3, None, square=0.05),
    Scene("checkerboard 9x6, 25 mm (0.4-1 m)", _checkerboard(9, 6, 0.025), (0.4, 1.0), 60, 0.2, None),
    Scene("200 keypoints on an A4 plane, distorted lens", _keypoints(200, 0.297, 0.21), (0.5, 1.2), 60, 1.0, DIST),
]


def _inside(px: np.ndarray) -> bool:
    return bool(np.all((px[:, 0] >= 0) & (px[:, 0] < WIDTH) & (px[:, 1] >= 0) & (px[:, 1] < HEIGHT)))


def evaluate(scene: Scene, trials: int, seed: int) -> Tuple[Dict[str, SolverErrors], Dict[str, int]]:
    """Per solver: rotation errors (deg), translation errors (%), whether the best candidate was
    the branch nearer the truth, and the count of failures."""
    rng = np.random.default_rng(seed)
    # Solver name -> the homography method of solve(), or None for solve_square.
    solvers: Dict[str, Optional[str]] = {"IPPE+HO": "ho", "IPPE+DLT": "dlt"}
    if scene.square is not None:
        solvers = {"IPPE square (analytic H)": None, **solvers}
    res: Dict[str, SolverErrors] = {k: ([], [], [], []) for k in solvers}
    failures = {k: 0 for k in solvers}
    done = 0
    while done < trials:
        R, t = random_pose(rng, scene.depth, scene.max_tilt_deg)
        obj = scene.object_points(rng)
        px = project(obj, R, t, scene.dist)
        if not _inside(px):
            continue
        done += 1
        noisy = px + rng.normal(0, scene.noise_px, px.shape)
        for name, homography in solvers.items():
            try:
                if homography is None:
                    assert scene.square is not None  # solve_square is listed only for square scenes
                    sol = solve_square(noisy, scene.square, K, scene.dist)
                else:
                    sol = solve(obj, noisy, K, scene.dist, homography=homography)
            except PlanarPoseError:
                failures[name] += 1
                continue
            e = [rotation_error_deg(c.R, R) for c in sol]
            rot, tra, branch, amb = res[name]
            amb.append(sol.ambiguity)
            rot.append(e[0])
            tra.append(float(100 * np.linalg.norm(sol.best.t - t) / np.linalg.norm(t)))
            branch.append(e[0] <= e[1])
    return res, failures


def _median_time(f: Callable[[], object], repeats: int = 7, number: int = 300) -> float:
    """Median over ``repeats`` blocks of the time per call, seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            f()
        times.append((time.perf_counter() - t0) / number)
    return float(np.median(times))


#: The lens models of the timing table: none, and OpenCV's 5- and 8-coefficient models.
TIMING_LENSES = (
    ("none", None),
    ("5 coeff.", DIST),
    ("8 coeff.", np.array([0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04])),
)


def time_against_opencv(seed: int, stream: TextIO, blocks: Tuple[int, int] = (7, 300)) -> None:
    """Per-call times of planarpose (a Camera built once, as a tracker holds it) and of
    cv2.solvePnPGeneric on the same noisy pixels, for each lens model of TIMING_LENSES."""
    try:
        import cv2
    except ImportError:
        print("\nTiming against OpenCV skipped: OpenCV is not installed (pip install 'planarpose[cv]').", file=stream)
        return
    rng = np.random.default_rng(seed)
    repeats, number = blocks
    print(
        f"\nTime per call, median of {repeats} blocks (this run, this machine; OpenCV",
        cv2.__version__ + "), planarpose / OpenCV and the ratio, per lens model:",
        file=stream,
    )
    header = "".join(f"{name:>26}" for name, _ in TIMING_LENSES)
    print(f"  {'problem':<28}{header}", file=stream)
    R, t = random_pose(rng, (0.3, 0.6), 50)
    marker = _marker(0.05)(rng)
    problems: List[Tuple[str, np.ndarray, Optional[int]]] = [("square marker (IPPE_SQUARE)", marker, None)]
    for count in (10, 100):
        problems.append((f"n = {count} points (IPPE)", _keypoints(count, 0.3, 0.2)(rng), count))
    for label, obj, n in problems:
        cells = []
        for _, dist in TIMING_LENSES:
            camera = Camera(K, dist)
            px = camera.project_points(obj, R, t) + rng.normal(0, 0.5, (len(obj), 2))
            if n is None:
                tp = _median_time(lambda: solve_square(px, 0.05, camera), repeats, number)
                flag = cv2.SOLVEPNP_IPPE_SQUARE
            else:
                tp = _median_time(lambda: solve(obj, px, camera), repeats, number)
                flag = cv2.SOLVEPNP_IPPE
            tc = _median_time(lambda: cv2.solvePnPGeneric(obj, px, K, dist, flags=flag), repeats, number)
            cells.append(f"{tp * 1e6:.2f} / {tc * 1e6:.2f} us {tc / tp:4.1f}x")
        print(f"  {label:<28}" + "".join(f"{c:>26}" for c in cells), file=stream)


def run(
    trials: int = 500,
    seed: int = 2014,
    out: Optional[str] = "planarpose_demo",
    timing: bool = True,
    stream: Optional[TextIO] = None,
    quick: bool = False,
) -> int:
    """The demo; ``quick``: the same scenes, checks and sections on ``QUICK_TRIALS`` scenes per
    configuration and shorter timing blocks (a few seconds)."""
    stream = stream or sys.stdout
    if trials < 1:
        raise PlanarPoseError(f"--trials must be >= 1, got {trials}")
    if quick:
        trials = min(trials, QUICK_TRIALS)
    print(
        f"planarpose demo: {trials} seeded scenes per configuration (seed {seed}), K f = 1000 px, {WIDTH}x{HEIGHT}",
        file=stream,
    )
    print(
        "Errors against ground truth: rotation in degrees, translation in % of the distance. 'right branch':",
        file=stream,
    )
    print(
        "how often the best candidate is the one nearer the truth; 'ambiguity': median rms2/rms1 (near 1:", file=stream
    )
    print("the image cannot tell the two poses apart, and planarpose says so instead of guessing).", file=stream)
    header = (
        f"  {'solver':<26}{'rot mean':>10}{'rot median':>12}{'t mean %':>10}{'t median %':>12}"
        f"{'right branch':>14}{'ambiguity':>11}"
    )
    for i, scene in enumerate(SCENES):
        res, failures = evaluate(scene, trials, seed + i)
        noise = f"noise {scene.noise_px} px" + (", 5-coefficient distortion" if scene.dist is not None else "")
        print(f"\n{scene.name} ({noise})", file=stream)
        print(header, file=stream)
        for name, (rot, tra, branch, amb) in res.items():
            if not rot:
                print(f"  {name:<26} all {failures[name]} failed", file=stream)
                continue
            rot_deg, tra_pct = np.array(rot), np.array(tra)
            fail = f"  ({failures[name]} failed)" if failures[name] else ""
            print(
                f"  {name:<26}{rot_deg.mean():>10.4f}{np.median(rot_deg):>12.4f}"
                f"{tra_pct.mean():>10.4f}{np.median(tra_pct):>12.4f}"
                f"{100 * np.mean(branch):>13.1f}%{np.median(amb):>11.3g}{fail}",
                file=stream,
            )
    if timing:
        time_against_opencv(seed, stream, QUICK_TIMING if quick else (7, 300))
    try:
        from .apps import demo_pipeline
    except ImportError as e:
        print(f"\nImage pipeline skipped ({e}); install planarpose[cv] for it.", file=stream)
        return 0
    print(
        "\nMarker-board image pipeline (rendered in memory, detected with OpenCV, posed with planarpose):", file=stream
    )
    demo_pipeline.run(Path(out) if out else None, stream)
    return 0
