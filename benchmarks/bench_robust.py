"""Robust planar pose under outliers, from Python: ``planarpose.solve_ransac`` (LO-MSAC + IPPE)
against PoseLib's ``estimate_absolute_pose`` (LO-RANSAC + P3P + LM), ``cv2.solvePnPRansac`` and
``cv2.findHomography(USAC_MAGSAC)`` followed by IPPE on its inliers, on the same seeded scenes,
with the same threshold for all, in one run.

    python benchmarks/bench_robust.py [--quick] [--trials N] [--threshold PX] [--n 200] [--outliers 0.3]
                                      [--no-zhang] [--clock cpu|wall] [--markdown OUT.md]

Synthetic scenes: a 640 x 480 camera with f = 800 px; n points uniform on a unit square 1.5-3
units away (the target spans 270-530 px) with up to 50 deg of tilt; 1 px Gaussian noise; a
fraction of the correspondences replaced by points uniform over the image (the generator of
``crates/planarpose/examples/support/scenes.rs``, redrawn with numpy). Reported per (n, outlier
ratio) and method: success rate (rotation error < 1 deg), median rotation error (deg), median
translation error (% of the distance), median time per call, and PoseLib's median time over
each method's.

Zhang's calibration corners (``../shared/data/zhang_calibration``, 5 views of 256 corners with
published intrinsics and poses) with 10-50 % of the corners replaced by points anywhere in the
image at least 5 px from the corner: rotation error to the published pose. planarpose takes the
pixels through Zhang's camera (skew, radial distortion); the peers, which have no skew, take the
undistorted points re-expressed as pixels of the same focal lengths (``fx·x + cx``,
``fy·y + cy``), so every method sees distortion-free data at the same pixel scale and the same
threshold. Plain ``planarpose.solve`` (no outlier handling) is listed for reference.

Timing: every call is timed from Python (conversion included), single-threaded (OpenCV set to
one thread), by the thread's CPU time by default (``--clock wall`` for elapsed time), the
methods interleaved scene by scene: the machine is shared, so read medians and ratios from one
run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import planarpose

try:
    import cv2
except ImportError:  # pragma: no cover
    cv2 = None
try:
    import poselib
except ImportError:  # pragma: no cover
    poselib = None

ROOT = Path(__file__).resolve().parents[1]
K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
WIDTH, HEIGHT = 640.0, 480.0
NS = (50, 200, 1000)
RATIOS = (0.0, 0.1, 0.3, 0.5, 0.7, 0.8)
ZHANG_RATIOS = (0.1, 0.3, 0.5)

#: The clock of every timing (set by --clock).
clock = time.thread_time


def rotation_between(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    if s < 1e-15:
        return np.eye(3)
    return planarpose.rodrigues(axis / s * np.arctan2(s, a @ b))


def scene(rng, n, ratio):
    """(model (n, 2), image (n, 2), R, t) as in examples/support/scenes.rs."""
    camera = planarpose.Camera(K)
    while True:
        depth = rng.uniform(1.5, 3.0)
        ray = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), 1.0])
        spin = planarpose.rodrigues([0, 0, rng.uniform(0, 2 * np.pi)])
        a = rng.uniform(0, 2 * np.pi)
        tilt = planarpose.rodrigues(np.array([np.cos(a), np.sin(a), 0]) * np.radians(rng.uniform(0, 50)))
        R = rotation_between(np.array([0, 0, 1.0]), ray) @ tilt @ spin
        t = ray * depth
        model = rng.uniform(-0.5, 0.5, (n, 2))
        if ((np.c_[model, np.zeros(n)] @ R.T + t)[:, 2] <= 0).any():
            continue
        px = camera.project_points(model, R, t)
        if (px < 0).any() or (px[:, 0] >= WIDTH).any() or (px[:, 1] >= HEIGHT).any():
            continue
        img = px + rng.normal(0, 1, (n, 2))
        k = round(ratio * n)
        out = rng.choice(n, k, replace=False)
        img[out] = rng.uniform([0, 0], [WIDTH, HEIGHT], (k, 2))
        return model, img, R, t


def errors(R, t, R0, t0):
    """Rotation error (deg) and translation error (% of the distance)."""
    if R is None:
        return np.inf, np.inf
    rot = float(np.degrees(planarpose.rotation_angle(R, R0)))
    return rot, 100.0 * float(np.linalg.norm(t - t0) / np.linalg.norm(t0))


def timed(call):
    t0 = clock()
    out = call()
    return out, clock() - t0


def run_planarpose(model, img, thr, camera=K):
    def call():
        try:
            return planarpose.solve_ransac(model, img, camera, threshold=thr)
        except planarpose.NoConsensusError:
            return None

    rs, dt = timed(call)
    if rs is None:
        return None, None, dt
    return np.asarray(rs.best.R), np.asarray(rs.best.t), dt


def run_poselib(model, img, thr, Kp=K):
    cam = {
        "model": "PINHOLE",
        "width": int(WIDTH),
        "height": int(HEIGHT),
        "params": [Kp[0, 0], Kp[1, 1], Kp[0, 2], Kp[1, 2]],
    }
    obj = np.c_[model, np.zeros(len(model))]
    (pose, _), dt = timed(lambda: poselib.estimate_absolute_pose(img, obj, cam, {"max_reproj_error": thr}, {}))
    return pose.R, np.asarray(pose.t), dt


def run_pnp_ransac(model, img, thr, Kp=K):
    obj = np.c_[model, np.zeros(len(model))]
    (ok, rvec, tvec, _), dt = timed(
        lambda: cv2.solvePnPRansac(obj, img, Kp, None, iterationsCount=10000, reprojectionError=thr, confidence=0.9999)
    )
    if not ok:
        return None, None, dt
    return planarpose.rodrigues(rvec.ravel()), tvec.ravel(), dt


def run_magsac_ippe(model, img, thr, Kp=K):
    def call():
        H, mask = cv2.findHomography(model, img, cv2.USAC_MAGSAC, thr, maxIters=10000, confidence=0.9999)
        if H is None:
            return None
        keep = mask.ravel().astype(bool)
        if keep.sum() < 4:
            return None
        return planarpose.solve(model[keep], img[keep], Kp, refine=True)

    sol, dt = timed(call)
    if sol is None:
        return None, None, dt
    return np.asarray(sol.best.R), np.asarray(sol.best.t), dt


def run_plain_solve(model, img, thr, camera=K):
    sol, dt = timed(lambda: planarpose.solve(model, img, camera, refine=True))
    return np.asarray(sol.best.R), np.asarray(sol.best.t), dt


def peers():
    methods = {}
    if poselib is not None:
        methods["PoseLib"] = run_poselib
    if cv2 is not None:
        methods["cv2 USAC_MAGSAC + IPPE"] = run_magsac_ippe
        methods["cv2.solvePnPRansac"] = run_pnp_ransac
    return methods


def synthetic(args, lines):
    methods = {"planarpose": run_planarpose, **peers()}
    names = list(methods)
    lines += [
        "| n | outliers | " + " | ".join(names) + " | planarpose speed-up over PoseLib |",
        "|---|---|" + "---|" * len(names) + "---|",
    ]
    targets = []
    speed_target = None
    for n in args.n:
        for ratio in args.outliers:
            rng = np.random.default_rng(1000 * n + round(100 * ratio))
            scenes = [scene(rng, n, ratio) for _ in range(args.trials)]
            # Methods interleaved scene by scene, so that a change of the machine's load hits all alike.
            rot = {name: [] for name in methods}
            tr = {name: [] for name in methods}
            secs = {name: [] for name in methods}
            for model, img, R0, t0 in scenes:
                for name, fn in methods.items():
                    R, t, dt = fn(model, img, args.threshold)
                    e = errors(R, t, R0, t0)
                    rot[name].append(e[0])
                    tr[name].append(e[1])
                    secs[name].append(dt)
            stats = {
                name: (
                    np.mean(np.array(rot[name]) < 1.0),
                    np.median(rot[name]),
                    np.median(tr[name]),
                    float(np.median(secs[name])),
                )
                for name in methods
            }
            cells = [f"{100 * ok:.0f} %, {mr:.3f}°, {mt:.3f} %, {s * 1e3:.3f} ms" for ok, mr, mt, s in stats.values()]
            speed = stats["PoseLib"][3] / stats["planarpose"][3] if "PoseLib" in stats else float("nan")
            lines.append(f"| {n} | {round(100 * ratio)} % | " + " | ".join(cells) + f" | {speed:.1f}x |")
            print(lines[-1], file=sys.stderr)
            if "PoseLib" in stats and ratio <= 0.7:
                ours, theirs = stats["planarpose"], stats["PoseLib"]
                targets.append(ours[0] >= theirs[0] and ours[1] <= theirs[1] and ours[2] <= theirs[2])
            if "PoseLib" in stats and n == 200 and round(100 * ratio) == 30:
                speed_target = speed
    lines += [
        "",
        f"{args.trials} seeded scenes per row; each cell: success (rotation error < 1°), median rotation "
        f"error, median translation error (% of the distance), median {clock_name()} per call from Python; "
        f"threshold {args.threshold:g} px for all.",
    ]
    if targets:
        lines.append(
            "Targets: success and median rotation and translation errors at least PoseLib's at every outlier "
            f"ratio up to 70 %: met in {sum(targets)} of {len(targets)} rows"
            + ("" if speed_target is None else f"; >= 5x faster than PoseLib at n = 200, 30 %: {speed_target:.1f}x")
            + "."
        )


def zhang_data():
    for base in (ROOT.parent / "shared" / "data", Path("/work/shared/data")):
        d = base / "zhang_calibration"
        if (d / "Model.txt").exists():
            return d
    return None


def zhang(args, lines):
    d = zhang_data()
    if d is None:
        lines.append("Zhang's corners: data not found (../shared/data/zhang_calibration); skipped.")
        return
    rows = [
        ln.split() for ln in (d / "calibration-result-zhang-withdistortion.txt").read_text().splitlines() if ln.split()
    ]
    a, c, b, u0, v0 = map(float, rows[0])
    camera = planarpose.Camera([[a, c, u0], [0, b, v0], [0, 0, 1.0]], [*map(float, rows[1]), 0.0, 0.0])
    Kp = np.array([[a, 0, u0], [0, b, v0], [0, 0, 1.0]])
    model = np.loadtxt(d / "Model.txt").reshape(-1, 2)
    views = []
    for i in range(5):
        u, _, vt = np.linalg.svd(np.array(rows[2 + 4 * i : 5 + 4 * i], float))
        views.append((u @ vt, np.array(rows[5 + 4 * i], float), np.loadtxt(d / f"data{i + 1}.txt").reshape(-1, 2)))
    methods = {
        "planarpose.solve_ransac": lambda m, px, ideal: run_planarpose(m, px, args.threshold, camera),
        "planarpose.solve (no outlier handling)": lambda m, px, ideal: run_plain_solve(m, px, args.threshold, camera),
    }
    for name, fn in peers().items():
        methods[name] = lambda m, px, ideal, fn=fn: fn(m, ideal, args.threshold, Kp)
    lines += [
        "",
        "Zhang's corners (5 views x 256) with injected outliers: rotation error to the published pose, "
        "median / max over views and 4 seeds (deg), median time.",
        "",
        "| outliers | " + " | ".join(methods) + " |",
        "|---|" + "---|" * len(methods),
    ]
    rng = np.random.default_rng(10)
    for ratio in ZHANG_RATIOS:
        errs = {name: [] for name in methods}
        secs = {name: [] for name in methods}
        for R0, t0, clean in views:
            for _ in range(4):
                image = clean.copy()
                out = rng.choice(256, int(ratio * 256), replace=False)
                for i in out:
                    while np.hypot(*(image[i] - clean[i])) <= 5.0:
                        image[i] = rng.uniform([0, 0], [640, 480])
                n = camera.normalize(image)
                ideal = n * [a, b] + [u0, v0]
                for name, fn in methods.items():
                    R, t, dt = fn(model, image, ideal)
                    errs[name].append(errors(R, t, R0, t0)[0])
                    secs[name].append(dt)
        cells = [
            f"{np.median(errs[k]):.3f} / {np.max(errs[k]):.3f}°, {1e3 * np.median(secs[k]):.3f} ms" for k in methods
        ]
        lines.append(f"| {round(100 * ratio)} % | " + " | ".join(cells) + " |")
        print(lines[-1], file=sys.stderr)


def clock_name():
    return "thread CPU time" if clock is time.thread_time else "elapsed time"


def main():
    global clock
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 scenes per cell")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--threshold", type=float, default=2.0, help="inlier threshold, pixels")
    ap.add_argument("--n", type=int, nargs="+", default=list(NS), help="point counts")
    ap.add_argument("--outliers", type=float, nargs="+", default=list(RATIOS), help="outlier ratios")
    ap.add_argument("--no-zhang", action="store_true", help="skip Zhang's corners")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu", help="thread CPU time (default) or elapsed")
    ap.add_argument("--markdown", type=Path, help="also write the tables here")
    args = ap.parse_args()
    if args.quick:
        args.trials = 20
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter
    if cv2 is not None:
        cv2.setNumThreads(1)
    lines = []
    synthetic(args, lines)
    if not args.no_zhang:
        zhang(args, lines)
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()
