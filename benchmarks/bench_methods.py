"""Time per call of every pose method at the n of the paper's Table 12, in Rust and from Python,
in one run, with the ratios to IPPE+HO and to OpenCV's EPNP, SQPNP and IPPE.

    python benchmarks/bench_methods.py [--quick] [--markdown OUT.md]

The Rust column comes from ``cargo run --release --example time_methods`` (single thread,
normalised input, median over seeded configurations); the Python column times
``planarpose.estimate`` (pixels through K) on the same kind of scenes in this process, beside
cv2.solvePnPGeneric. The machine is shared: read medians and ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import planarpose

try:
    import cv2
except ImportError:  # pragma: no cover
    cv2 = None

ROOT = Path(__file__).resolve().parents[1]
GRID = (4, 6, 10, 60, 160, 340, 500, 700)
K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])


def rust_times(quick: bool) -> dict:
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "planarpose", "--example", "time_methods"]
    if quick:
        cmd += ["--", "--quick"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=True).stdout
    res = {}
    for line in out.splitlines():
        r = json.loads(line)
        res[(r["method"], r["n"])] = r["seconds"]
    return res


def scene(rng, n):
    """§4.1-style scene: f = 800, a 300-wide square at depth U(400, 1600), 1 px noise."""
    while True:
        obj = np.c_[rng.uniform(-150, 150, (n, 2)), np.zeros(n)]
        rv = rng.normal(0, 0.5, 3)
        R = planarpose.rodrigues(rv)
        t = np.array([rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(400, 1600)])
        x = obj @ R.T + t
        if (x[:, 2] > 1).all():
            img = (x[:, :2] / x[:, 2:]) * 800 + [320, 240] + rng.normal(0, 1, (n, 2))
            return obj, img


def median_time(call, configs, min_seconds):
    times = []
    for args in configs:
        try:
            call(*args)
        except (planarpose.PlanarPoseError, Exception):
            continue
        reps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < min_seconds:
            call(*args)
            reps += 1
        times.append((time.perf_counter() - t0) / reps)
    return float(np.median(times)) if times else float("nan")


def fmt(s):
    if not np.isfinite(s):
        return "—"
    return f"{s * 1e6:.1f} µs" if s >= 1e-6 else f"{s * 1e9:.0f} ns"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--markdown", help="also write the table as Markdown to this file")
    args = ap.parse_args()
    nconf, min_s = (5, 2e-3) if args.quick else (15, 1e-2)
    print("Rust timings (cargo run --release --example time_methods) ...", file=sys.stderr)
    rust = rust_times(args.quick)
    rng = np.random.default_rng(500)
    configs = {n: [scene(rng, n) for _ in range(nconf)] for n in GRID}
    names = [m["name"] for m in planarpose.methods()]
    py = {}
    for name in names:
        for n in GRID:
            py[(name, n)] = median_time(lambda o, i, name=name: planarpose.estimate(name, o, i, K), configs[n], min_s)
    peers = {}
    if cv2 is not None:
        for label, flag in (
            ("OpenCV EPNP", cv2.SOLVEPNP_EPNP),
            ("OpenCV SQPNP", cv2.SOLVEPNP_SQPNP),
            ("OpenCV IPPE", cv2.SOLVEPNP_IPPE),
        ):
            for n in GRID:
                peers[(label, n)] = median_time(
                    lambda o, i, f=flag: cv2.solvePnPGeneric(o, i, K, None, flags=f), configs[n], min_s
                )

    lines = []
    header = "| method | " + " | ".join(f"n = {n}" for n in GRID) + " |"
    lines += ["Rust core, time per call (single thread):", "", header, "|" + "---|" * (len(GRID) + 1)]
    for name in names:
        lines.append(f"| {name} | " + " | ".join(fmt(rust.get((name, n), float("nan"))) for n in GRID) + " |")
    lines += [
        "",
        "From Python (planarpose.estimate, pixels), with the ratio to IPPE+HO from Python:",
        "",
        header,
        "|" + "---|" * (len(GRID) + 1),
    ]
    for name in names:
        cells = []
        for n in GRID:
            s, base = py[(name, n)], py[("ippe", n)]
            cells.append(f"{fmt(s)} ({s / base:.1f}×)" if np.isfinite(s) else "—")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if peers:
        lines += [
            "",
            "OpenCV peers from Python, and their time over planarpose IPPE+HO's (× = how many times slower OpenCV is):",
            "",
            header,
            "|" + "---|" * (len(GRID) + 1),
        ]
        for label in ("OpenCV EPNP", "OpenCV SQPNP", "OpenCV IPPE"):
            cells = [f"{fmt(peers[(label, n)])} ({peers[(label, n)] / py[('ippe', n)]:.1f}×)" for n in GRID]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
        lines += [
            "",
            "planarpose methods against OpenCV EPNP (OpenCV EPNP time / method time):",
            "",
            header,
            "|" + "---|" * (len(GRID) + 1),
        ]
        for name in names:
            cells = [
                f"{peers[('OpenCV EPNP', n)] / py[(name, n)]:.1f}×" if np.isfinite(py[(name, n)]) else "—" for n in GRID
            ]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text + "\n")


if __name__ == "__main__":
    main()
