"""Robust planar pose under outliers: planarpose's LO-MSAC + IPPE against PoseLib's
``estimate_absolute_pose`` (LO-RANSAC + P3P + LM), ``cv2.solvePnPRansac`` and
``cv2.findHomography(USAC_MAGSAC)`` followed by IPPE on its inliers, on the same seeded scenes,
with the same threshold for all, in one run.

    python benchmarks/bench_robust.py [--quick] [--trials N] [--threshold PX] [--n 200] [--outliers 0.3]
                                      [--markdown OUT.md]

Scenes: a 640 x 480 camera with f = 800 px; n points uniform on a unit square 1.5-3 units away
(the target spans 270-530 px) with up to 50 deg of tilt; 1 px Gaussian noise; a fraction of the
correspondences replaced by points uniform over the image (the generator of
``crates/planarpose/examples/support/scenes.rs``, redrawn here with numpy). Reported per
(n, outlier ratio) and method: success rate (rotation error < 1 deg), median rotation error
(deg), median translation error (% of the distance), median time per call.

planarpose is called through ``planarpose.solve_ransac`` when the bindings have it, otherwise
through the Rust example ``time_ransac --scenes FILE`` (single thread, median of repeated calls
per scene, no Python overhead), which solves the very scenes written by this script. The
machine is shared: read medians and ratios from one run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import planarpose
from planarpose.apps.geometry import pose_error, rodrigues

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


def rotation_between(a, b):
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis)
    if s < 1e-15:
        return np.eye(3)
    return rodrigues(axis / s * np.arctan2(s, a @ b))


def scene(rng, n, ratio):
    """(model (n, 2), image (n, 2), R, t) as in examples/support/scenes.rs."""
    while True:
        depth = rng.uniform(1.5, 3.0)
        ray = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), 1.0])
        spin = rodrigues([0, 0, rng.uniform(0, 2 * np.pi)])
        a = rng.uniform(0, 2 * np.pi)
        tilt = rodrigues(np.array([np.cos(a), np.sin(a), 0]) * np.radians(rng.uniform(0, 50)))
        R = rotation_between(np.array([0, 0, 1.0]), ray) @ tilt @ spin
        t = ray * depth
        model = rng.uniform(-0.5, 0.5, (n, 2))
        xc = np.c_[model, np.zeros(n)] @ R.T + t
        px = xc[:, :2] / xc[:, 2:] * 800 + [320, 240]
        if (xc[:, 2] <= 0).any() or (px < 0).any() or (px[:, 0] >= WIDTH).any() or (px[:, 1] >= HEIGHT).any():
            continue
        img = px + rng.normal(0, 1, (n, 2))
        k = round(ratio * n)
        out = rng.choice(n, k, replace=False)
        img[out] = rng.uniform([0, 0], [WIDTH, HEIGHT], (k, 2))
        return model, img, R, t


def errors(R, t, R0, t0):
    e = pose_error(R, t, R0, t0)
    return e["rotation_deg"], e["translation_pct"]


def timed(call):
    t0 = time.perf_counter()
    out = call()
    return out, time.perf_counter() - t0


def run_poselib(model, img, thr):
    cam = {"model": "PINHOLE", "width": int(WIDTH), "height": int(HEIGHT), "params": [800.0, 800.0, 320.0, 240.0]}
    obj = np.c_[model, np.zeros(len(model))]
    (pose, _), dt = timed(lambda: poselib.estimate_absolute_pose(img, obj, cam, {"max_reproj_error": thr}, {}))
    return pose.R, np.asarray(pose.t), dt


def run_pnp_ransac(model, img, thr):
    obj = np.c_[model, np.zeros(len(model))]
    (ok, rvec, tvec, _), dt = timed(
        lambda: cv2.solvePnPRansac(obj, img, K, None, iterationsCount=10000, reprojectionError=thr, confidence=0.9999)
    )
    if not ok:
        return None, None, dt
    return cv2.Rodrigues(rvec)[0], tvec.ravel(), dt


def run_magsac_ippe(model, img, thr):
    def call():
        H, mask = cv2.findHomography(model, img, cv2.USAC_MAGSAC, thr, maxIters=10000, confidence=0.9999)
        if H is None:
            return None
        keep = mask.ravel().astype(bool)
        if keep.sum() < 4:
            return None
        return planarpose.solve(model[keep], img[keep], K, refine=True)

    sol, dt = timed(call)
    if sol is None:
        return None, None, dt
    return np.asarray(sol.best.R), np.asarray(sol.best.t).ravel(), dt


def run_planarpose_python(model, img, thr):
    sol, dt = timed(lambda: planarpose.solve_ransac(model, img, K, threshold=thr))
    return np.asarray(sol.best.R), np.asarray(sol.best.t).ravel(), dt


def run_planarpose_rust(scenes, thr):
    """Solves the scenes with the Rust example; [(R, t, seconds)] in scene order."""
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        for model, img, _, _ in scenes:
            f.write(f"{len(model)} 800 800 320 240\n")
            for m, p in zip(model, img):
                f.write(f"{float(m[0])!r} {float(m[1])!r} {float(p[0])!r} {float(p[1])!r}\n")
        path = f.name
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "planarpose", "--example", "time_ransac"]
    cmd += ["--", "--scenes", path, "--threshold", str(thr)]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    Path(path).unlink()
    res = []
    for line in out.splitlines():
        v = [float(x) for x in line.split()]
        R, t = np.array(v[1:10]).reshape(3, 3), np.array(v[10:13])
        res.append((None, None, v[0]) if not np.isfinite(R).all() else (R, t, v[0]))
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 scenes per cell")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--threshold", type=float, default=2.0, help="inlier threshold, pixels")
    ap.add_argument("--n", type=int, nargs="+", default=list(NS), help="point counts")
    ap.add_argument("--outliers", type=float, nargs="+", default=list(RATIOS), help="outlier ratios")
    ap.add_argument("--markdown", type=Path, help="also write the table here")
    args = ap.parse_args()
    trials = 20 if args.quick else args.trials
    methods = {}
    if poselib is not None:
        methods["PoseLib"] = run_poselib
    if cv2 is not None:
        methods["cv2.solvePnPRansac"] = run_pnp_ransac
        methods["cv2 USAC_MAGSAC + IPPE"] = run_magsac_ippe
    native = hasattr(planarpose, "solve_ransac")
    lines = [
        f"Threshold {args.threshold} px for all, {trials} scenes per cell; planarpose "
        + ("from Python" if native else "timed in Rust (time_ransac example)")
        + "; ratio = PoseLib's median time / the method's.",
        "",
        "| n | outliers | method | success | median rot (deg) | median t (%) | median time | vs PoseLib |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in args.n:
        for ratio in args.outliers:
            rng = np.random.default_rng(1000 * n + round(100 * ratio))
            scenes = [scene(rng, n, ratio) for _ in range(trials)]
            results = {}
            if native:
                results["planarpose"] = [run_planarpose_python(m, i, args.threshold) for m, i, _, _ in scenes]
            else:
                results["planarpose"] = run_planarpose_rust(scenes, args.threshold)
            for name, fn in methods.items():
                results[name] = [fn(m, i, args.threshold) for m, i, _, _ in scenes]
            base = None
            rows = []
            for name, res in results.items():
                rot, tr, secs = [], [], []
                for (R, t, dt), (_, _, R0, t0) in zip(res, scenes):
                    secs.append(dt)
                    if R is None:
                        rot.append(np.inf)
                        tr.append(np.inf)
                    else:
                        e = errors(R, t, R0, t0)
                        rot.append(e[0])
                        tr.append(e[1])
                rot, tr = np.array(rot), np.array(tr)
                med_t = float(np.median(secs))
                if name == "PoseLib":
                    base = med_t
                rows.append((name, np.mean(rot < 1.0), np.median(rot), np.median(tr), med_t))
            for name, ok, mr, mt, secs in rows:
                ratio_s = f"{base / secs:.1f}x" if base else "-"
                lines.append(
                    f"| {n} | {int(100 * ratio)} % | {name} | {100 * ok:.0f} % | {mr:.3f} | {mt:.3f} | "
                    f"{secs * 1e3:.3f} ms | {ratio_s} |"
                )
            print("\n".join(lines[-len(rows) :]), file=sys.stderr)
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()
