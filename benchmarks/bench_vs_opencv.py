"""Time per pose: planarpose against OpenCV, side by side in one run, with ratios.

    python benchmarks/bench_vs_opencv.py [--quick] [--json OUT.json]

Single calls: the median over repeated blocks of the time per call, for a square marker and
n = 4, 10, 50, 500, 1000 points, of planarpose (solve_square / solve) and of
cv2.solvePnPGeneric with SOLVEPNP_IPPE_SQUARE / SOLVEPNP_IPPE / SOLVEPNP_SQPNP.
Batches: planarpose's solve_square_batch / solve_batch on 10^5 problems (fewer for n >= 500,
stated in the output) against a Python loop of OpenCV calls over the same problems.
The machine is shared and noisy: read the ratios, and the medians rather than single runs.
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


def rodrigues(r):
    return cv2.Rodrigues(np.asarray(r, dtype=np.float64))[0]


def scenes(rng, n, m, sigma=0.5):
    """m problems of n points on a 20 cm plane at 0.4-1.5 m, noisy pixels; n = 0 means a square."""
    square = n == 0
    npts = 4 if square else n
    obj = np.zeros((m, npts, 3))
    img = np.zeros((m, npts, 2))
    h = 0.05
    for i in range(m):
        if square:
            obj[i] = [[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]]
        else:
            obj[i, :, :2] = rng.uniform(-0.1, 0.1, (n, 2))
        R = rodrigues(rng.normal(0, 0.4, 3))
        t = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(0.4, 1.5)])
        x = obj[i] @ R.T + t
        img[i] = (x[:, :2] / x[:, 2:]) @ K[:2, :2].T + K[:2, 2] + rng.normal(0, sigma, (npts, 2))
    return obj, img


def median_time(f, number, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            f()
        ts.append((time.perf_counter() - t0) / number)
    return float(np.median(ts))


def fmt(s):
    return f"{s * 1e9:8.0f} ns" if s < 1e-6 else f"{s * 1e6:8.2f} us"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and smaller batches")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args()
    rng = np.random.default_rng(12)
    repeats = 5 if args.quick else 9
    results = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "opencv": cv2.__version__,
        "single": [],
        "batch": [],
    }
    print(
        f"planarpose {planarpose.__version__} vs OpenCV {cv2.__version__} on {results['machine']}; medians of {repeats} blocks\n"
    )

    print("Single calls (time per pose; ratio = OpenCV / planarpose)")
    print(f"  {'problem':<14}{'planarpose':>13}{'IPPE(_SQUARE)':>15}{'ratio':>8}{'SQPNP':>13}{'ratio':>8}")
    for n in (0, 4, 10, 50, 500, 1000):
        obj, img = scenes(rng, n, 1)
        o, p = obj[0], img[0]
        number = max(50, int(20000 / max(n, 4))) // (4 if args.quick else 1)
        if n == 0:
            ours = median_time(lambda: planarpose.solve_square(p, 0.1, K), number, repeats)
            ippe = median_time(
                lambda: cv2.solvePnPGeneric(o, p, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE), number, repeats
            )
        else:
            ours = median_time(lambda: planarpose.solve(o, p, K), number, repeats)
            ippe = median_time(lambda: cv2.solvePnPGeneric(o, p, K, None, flags=cv2.SOLVEPNP_IPPE), number, repeats)
        sqpnp = median_time(lambda: cv2.solvePnPGeneric(o, p, K, None, flags=cv2.SOLVEPNP_SQPNP), number, repeats)
        name = "square marker" if n == 0 else f"n = {n}"
        print(f"  {name:<14}{fmt(ours):>13}{fmt(ippe):>15}{ippe / ours:>7.1f}x{fmt(sqpnp):>13}{sqpnp / ours:>7.1f}x")
        results["single"].append(
            {"problem": name, "planarpose_s": ours, "opencv_ippe_s": ippe, "opencv_sqpnp_s": sqpnp}
        )

    print("\nBatches (time per pose; planarpose batch call on all cores vs a Python loop of OpenCV calls)")
    print(f"  {'problem':<14}{'M':>8}{'planarpose':>13}{'OpenCV loop':>14}{'ratio':>9}")
    for n in (0, 10, 50, 500, 1000):
        m = (100_000 if n <= 50 else 10_000) // (10 if args.quick else 1)
        obj, img = scenes(rng, n, m)
        if n == 0:
            ours = median_time(lambda: planarpose.solve_square_batch(img, 0.1, K), 1, 3)
            sub = min(m, 20_000 // (4 if args.quick else 1))
            o = obj[0]
            t0 = time.perf_counter()
            for i in range(sub):
                cv2.solvePnPGeneric(o, img[i], K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            theirs = (time.perf_counter() - t0) / sub
        else:
            ours = median_time(lambda: planarpose.solve_batch(obj, img, K), 1, 3)
            sub = min(m, 200_000 // n // (4 if args.quick else 1))
            t0 = time.perf_counter()
            for i in range(sub):
                cv2.solvePnPGeneric(obj[i], img[i], K, None, flags=cv2.SOLVEPNP_IPPE)
            theirs = (time.perf_counter() - t0) / sub
        ours /= m
        name = "square marker" if n == 0 else f"n = {n}"
        print(
            f"  {name:<14}{m:>8}{fmt(ours):>13}{fmt(theirs):>14}{theirs / ours:>8.1f}x   (OpenCV timed on {sub} items)"
        )
        results["batch"].append(
            {"problem": name, "m": m, "planarpose_s": ours, "opencv_loop_s": theirs, "opencv_items": sub}
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
