"""Time per pose: planarpose against OpenCV, side by side in one run, with ratios.

    python benchmarks/bench_vs_opencv.py [--quick] [--json OUT.json] [--models none,k5,k8,fisheye]

Single calls: the median over repeated blocks of the time per call, for a square marker and
n = 4, 10, 50, 100, 500, 1000 points, of planarpose (solve_square / solve) and of
cv2.solvePnPGeneric with SOLVEPNP_IPPE_SQUARE / SOLVEPNP_IPPE / SOLVEPNP_SQPNP, once per lens
model: no distortion, OpenCV 5 coefficients (k1 k2 p1 p2 k3), OpenCV 8 coefficients (rational)
and the fisheye model (Kannala-Brandt, 4 coefficients). For the fisheye model OpenCV's pipeline
is cv2.fisheye.undistortPoints followed by the solver on normalised points (OpenCV's solvers
take no fisheye model); planarpose takes the fisheye camera directly (when its Python binding
exposes one; otherwise the column says so).
Single calls are timed OpenCV-style (K and coefficients per call) and, in the last column,
through a planarpose.Camera built once.
Batches: planarpose's solve_square_batch / solve_batch on 10^5 problems (fewer for n >= 500,
stated in the output) against a Python loop of OpenCV calls over the same problems, without
distortion, with the 5 and the 8 coefficients, and with the 5 coefficients given per item
(K of shape (M, 3, 3), dist (M, 5): k5-rig, four cameras whose markers come in runs of 25;
k5-each, a distinct camera for every item). BatchSolution.rvec is
computed from R on first access: the square rows time the batch call and state that access's
cost apart.

Scenes: a 20 cm plane at 0.4-1.5 m, pixels projected by OpenCV (cv2.projectPoints or
cv2.fisheye.projectPoints) with Gaussian noise of 0.5 px, the size of a detector's corner error.
The machine is shared and noisy: timings are CPU time of the process by default (--clock wall
for elapsed time); read the ratios, and the medians rather than single runs.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

import planarpose

try:
    import cv2
except ImportError:  # pragma: no cover
    raise SystemExit("this benchmark compares against OpenCV: pip install opencv-python-headless") from None

K = np.array([[800.0, 0.0, 320.0], [0.0, 800.0, 240.0], [0.0, 0.0, 1.0]])
#: The lens models timed: OpenCV coefficient vectors, and the fisheye model's k1..k4.
MODELS = {
    "none": None,
    "k5": np.array([-0.21, 0.05, 8e-4, -6e-4, 0.012]),
    "k8": np.array([0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04]),
    "fisheye": np.array([0.05, -0.01, 0.003, -0.0005]),
}
SIGMA_PX = 0.5
SQUARE_SIDE = 0.1


def fisheye_camera(d):
    """planarpose's fisheye camera from K and k1..k4, or None when the binding has none yet."""
    camera_type = getattr(planarpose, "Camera", None)
    if camera_type is None:
        return None
    try:
        return camera_type(K, d, model="fisheye")
    except (TypeError, ValueError):
        return None


def project(obj, R, t, model, d):
    """Pixels of (N, 3) object points under (R, t) through the lens model, by OpenCV."""
    rvec = cv2.Rodrigues(R)[0]
    if model == "fisheye":
        px, _ = cv2.fisheye.projectPoints(obj.reshape(-1, 1, 3), rvec, t, K, d)
    else:
        px, _ = cv2.projectPoints(obj, rvec, t, K, d)
    return px.reshape(-1, 2)


def scenes(rng, n, m, model="none"):
    """m problems of n points on a 20 cm plane at 0.4-1.5 m, noisy pixels; n = 0 means a square."""
    d = MODELS[model]
    square = n == 0
    npts = 4 if square else n
    obj = np.zeros((m, npts, 3))
    img = np.zeros((m, npts, 2))
    h = SQUARE_SIDE / 2
    for i in range(m):
        if square:
            obj[i] = [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]
        else:
            obj[i, :, :2] = rng.uniform(-0.1, 0.1, (n, 2))
        R = cv2.Rodrigues(rng.normal(0, 0.4, 3))[0]
        t = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.4, 1.5)])
        img[i] = project(obj[i], R, t, model, d) + rng.normal(0, SIGMA_PX, (npts, 2))
    return obj, img


#: The clock timings read (set by --clock): CPU time of the process by default, which a shared,
#: loaded machine inflates far less than wall time (a process waiting for a core is not charged).
clock = time.process_time


def median_time(f, number, repeats):
    return median_times([f], number, repeats)[0]


def median_times(fs, number, repeats):
    """Median time per call of each of fs; their blocks alternate, so a change of the machine's
    load during the run affects all of them alike (None entries are skipped and stay None)."""
    ts = [[] for _ in fs]
    for _ in range(repeats):
        for f, t in zip(fs, ts):
            if f is None:
                continue
            t0 = clock()
            for _ in range(number):
                f()
            t.append((clock() - t0) / number)
    return [float(np.median(t)) if t else None for t in ts]


def fmt(s):
    if s is None:
        return "n/a"
    return f"{s * 1e9:8.0f} ns" if s < 1e-6 else f"{s * 1e6:8.2f} us"


def ratio(theirs, ours):
    return "n/a" if ours is None else f"{theirs / ours:.1f}x"


def opencv_calls(o, p, model, d, square):
    """OpenCV's IPPE(_SQUARE) and SQPNP on one problem, as closures (fisheye: undistort first)."""
    ippe_flag = cv2.SOLVEPNP_IPPE_SQUARE if square else cv2.SOLVEPNP_IPPE
    if model == "fisheye":
        eye = np.eye(3)

        def through_fisheye(flag):
            def call():
                q = cv2.fisheye.undistortPoints(p.reshape(-1, 1, 2), K, d)
                return cv2.solvePnPGeneric(o, q, eye, None, flags=flag)

            return call

        return through_fisheye(ippe_flag), through_fisheye(cv2.SOLVEPNP_SQPNP)
    return (
        lambda: cv2.solvePnPGeneric(o, p, K, d, flags=ippe_flag),
        lambda: cv2.solvePnPGeneric(o, p, K, d, flags=cv2.SOLVEPNP_SQPNP),
    )


def planarpose_call(o, p, model, d, square, camera_once=False):
    """planarpose's solve_square / solve on one problem, or None when the model is not bound.
    ``camera_once``: through a planarpose.Camera built beforehand (as a tracker holds it)
    rather than OpenCV-style K and coefficients per call."""
    if model == "fisheye":
        cam = fisheye_camera(d)
        if cam is None:
            return None
    elif camera_once:
        cam = planarpose.Camera(K, d)
    else:
        if square:
            return lambda: planarpose.solve_square(p, SQUARE_SIDE, K, d)
        return lambda: planarpose.solve(o, p, K, d)
    if square:
        return lambda: planarpose.solve_square(p, SQUARE_SIDE, cam)
    return lambda: planarpose.solve(o, p, cam)


def single_calls(rng, models, repeats, quick, results):
    print("Single calls (time per pose; ratio = OpenCV / planarpose)")
    for model in models:
        d = MODELS[model]
        print(f"\n  lens model: {model}" + ("" if d is None else f" {np.array2string(d, separator=', ')}"))
        print(
            f"  {'problem':<14}{'planarpose':>13}{'IPPE(_SQUARE)':>15}{'ratio':>8}{'SQPNP':>13}{'ratio':>8}"
            f"{'with Camera':>13}{'ratio':>8}"
        )
        for n in (0, 4, 10, 50, 100, 500, 1000):
            obj, img = scenes(rng, n, 1, model)
            o, p = obj[0], img[0]
            number = max(50, int(20000 / max(n, 4))) // (4 if quick else 1)
            ours_call = planarpose_call(o, p, model, d, n == 0)
            camera_call = planarpose_call(o, p, model, d, n == 0, camera_once=True)
            ippe_call, sqpnp_call = opencv_calls(o, p, model, d, n == 0)
            ours, ippe, sqpnp, with_camera = median_times(
                [ours_call, ippe_call, sqpnp_call, camera_call], number, repeats
            )
            name = "square marker" if n == 0 else f"n = {n}"
            print(
                f"  {name:<14}{fmt(ours):>13}{fmt(ippe):>15}{ratio(ippe, ours):>8}{fmt(sqpnp):>13}{ratio(sqpnp, ours):>8}"
                f"{fmt(with_camera):>13}{ratio(ippe, with_camera):>8}"
            )
            results["single"].append(
                {
                    "model": model,
                    "problem": name,
                    "planarpose_s": ours,
                    "opencv_ippe_s": ippe,
                    "opencv_sqpnp_s": sqpnp,
                    "planarpose_camera_s": with_camera,
                }
            )


def batch_time(call, warm=5, repeats=5):
    """(median time of `repeats` batch calls after `warm` untimed ones, time of the first call).

    A program that solves batch after batch (the frames of a video, a calibration sweep) runs
    warm: glibc's allocator adapts its mmap threshold to the output buffers' sizes within a few
    calls, after which a call reuses mapped memory. The first calls of a process instead pay the
    kernel's first touch of fresh pages for every output array (on this VM that costs more than
    the solve), so that figure is reported too.
    """
    t0 = clock()
    call()
    first = clock() - t0
    for _ in range(warm - 1):
        call()
    return median_time(call, 1, repeats), first


def loop_time(call, items, blocks=3):
    """Median time per item of `call(i)` over `blocks` blocks of the first `items` items, after
    one untimed call (its calls allocate only small arrays, warm from the first)."""
    call(0)
    per = max(1, items // blocks)
    ts = []
    for b in range(blocks):
        t0 = clock()
        for i in range(b * per, (b + 1) * per):
            call(i)
        ts.append((clock() - t0) / per)
    return float(np.median(ts))


def per_item_cameras(model, m, d):
    """K and coefficients of a batch's m items for `model`: shared, or one camera per item."""
    if not model.endswith(("-rig", "-each")):
        return K, d
    camera = (np.arange(m) // 25) % 4 if model.endswith("-rig") else np.arange(m)
    ks = np.repeat(K[None], m, axis=0)
    ks[:, 0, 0] *= 1 + 1e-12 * camera
    return ks, np.repeat(d[None], m, axis=0)


def batches(rng, models, quick, results):
    per = "CPU time per pose, summed over cores" if clock is time.process_time else "elapsed time per pose"
    print(
        f"\nBatches ({per}; planarpose batch call on all cores, median of 5 calls after 5"
        " untimed ones, vs a Python loop of OpenCV calls, median of 3 blocks after one untimed call)"
    )
    print(f"  {'lens':<8}{'problem':<14}{'M':>8}{'planarpose':>13}{'OpenCV loop':>14}{'ratio':>9}")
    # One camera per item (K (M, 3, 3), dist (M, 5)), the k5 scenes: k5-rig, a rig's batch whose
    # markers come in runs of 25 per camera (four cameras, cycling); k5-each, every item its own
    # camera. The cameras differ in the focal length by 1e-12 relative, which the scenes (and
    # OpenCV's loop, given the shared K) do not feel.
    rigs = ["k5-rig", "k5-each"] if "k5" in models else []
    for model in [m for m in models if m in ("none", "k5", "k8")] + rigs:
        base = model.split("-")[0]
        d = MODELS[base]
        for n in (0, 10, 50, 500, 1000):
            m = (100_000 if n <= 50 else 10_000) // (10 if quick else 1)
            obj, img = scenes(rng, n, m, base)
            ks, ds = per_item_cameras(model, m, d)
            rvec_s = None
            if n == 0:
                ours, first = batch_time(lambda: planarpose.solve_square_batch(img, SQUARE_SIDE, ks, ds))
                # BatchSolution.rvec is computed from R on first access: its cost, per marker.
                res = planarpose.solve_square_batch(img, SQUARE_SIDE, ks, ds)
                t0 = clock()
                _ = res.rvec
                rvec_s = (clock() - t0) / m
                sub = min(m, 20_000 // (4 if quick else 1))
                o = obj[0]
                theirs = loop_time(lambda i: cv2.solvePnPGeneric(o, img[i], K, d, flags=cv2.SOLVEPNP_IPPE_SQUARE), sub)
            else:
                ours, first = batch_time(lambda: planarpose.solve_batch(obj, img, ks, ds))
                sub = min(m, 200_000 // n // (4 if quick else 1))
                theirs = loop_time(lambda i: cv2.solvePnPGeneric(obj[i], img[i], K, d, flags=cv2.SOLVEPNP_IPPE), sub)
            ours /= m
            first /= m
            name = "square marker" if n == 0 else f"n = {n}"
            print(
                f"  {model:<8}{name:<14}{m:>8}{fmt(ours):>13}{fmt(theirs):>14}{theirs / ours:>8.1f}x"
                f"   (first call {fmt(first).strip()}; OpenCV timed on {sub} items"
                + (f"; reading .rvec then costs {fmt(rvec_s).strip()} per item" if rvec_s is not None else "")
                + ")"
            )
            results["batch"].append(
                {
                    "model": model,
                    "problem": name,
                    "m": m,
                    "planarpose_s": ours,
                    "planarpose_first_call_s": first,
                    "opencv_loop_s": theirs,
                    "opencv_items": sub,
                    "planarpose_rvec_access_s": rvec_s,
                }
            )


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and smaller batches")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    ap.add_argument("--models", default=",".join(MODELS), help="comma-separated lens models to time")
    ap.add_argument("--no-batches", action="store_true", help="single calls only")
    ap.add_argument("--no-single", action="store_true", help="batches only")
    ap.add_argument(
        "--clock",
        choices=("cpu", "wall"),
        default="cpu",
        help="cpu: process CPU time (default; batches then count every core's time, i.e. time per pose per core); "
        "wall: elapsed time (batches then show the speed-up of all cores, on an otherwise idle machine only)",
    )
    args = ap.parse_args()
    global clock
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    models = args.models.split(",")
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise SystemExit(f"unknown lens model(s) {unknown}; choose from {list(MODELS)}")
    rng = np.random.default_rng(12)
    repeats = 5 if args.quick else 9
    results = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "opencv": cv2.__version__,
        "sigma_px": SIGMA_PX,
        "clock": args.clock,
        "single": [],
        "batch": [],
    }
    print(
        f"planarpose {planarpose.__version__} vs OpenCV {cv2.__version__} on {results['machine']}; "
        f"medians of {repeats} blocks; {args.clock} time; pixel noise {SIGMA_PX} px\n"
    )
    if not args.no_single:
        single_calls(rng, models, repeats, args.quick, results)
    if not args.no_batches:
        batches(rng, models, args.quick, results)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
