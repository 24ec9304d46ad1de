"""Python call overhead of the bindings, in one run: solve_square with a prebuilt Camera against
K/dist arrays, and solve_square_batch per marker, beside OpenCV's IPPE_SQUARE call.

    python benchmarks/bench_bindings.py [--quick]

Medians of repeated blocks; the machine is shared, so compare the ratios of one run.
"""

from __future__ import annotations

import argparse

import numpy as np

import planarpose
from planarpose.demo import _median_time


def per_call(f, number: int, repeats: int) -> float:
    return _median_time(f, repeats=repeats, number=number)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    number, repeats = (2000, 5) if args.quick else (20000, 15)
    K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    camera, distorted = planarpose.Camera(K), planarpose.Camera(K, dist)
    corners = camera.project_points(
        planarpose.square_object_points(0.05), planarpose.rodrigues([0.3, -0.2, 0.1]), [0.02, -0.01, 0.4]
    )
    rows = [
        ("solve_square(corners, s, K)", lambda: planarpose.solve_square(corners, 0.05, K), number),
        ("solve_square(corners, s, Camera(K))", lambda: planarpose.solve_square(corners, 0.05, camera), number),
        ("solve_square(corners, s, K, dist)", lambda: planarpose.solve_square(corners, 0.05, K, dist), number // 4),
        (
            "solve_square(corners, s, Camera(K, dist))",
            lambda: planarpose.solve_square(corners, 0.05, distorted),
            number // 4,
        ),
    ]
    try:
        import cv2

        obj = planarpose.square_object_points(0.05)
        rows.append(
            (
                "cv2.solvePnPGeneric(IPPE_SQUARE)",
                lambda: cv2.solvePnPGeneric(obj, corners, K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE),
                number // 4,
            )
        )
    except ImportError:
        pass
    print("Per call, median of blocks (this run):")
    for name, f, n in rows:
        print(f"  {name:<44}{per_call(f, n, repeats) * 1e6:8.3f} us")
    M = 10_000 if args.quick else 100_000
    many = corners + np.random.default_rng(0).normal(0, 0.5, (M, 4, 2))
    print(f"solve_square_batch, M = {M}, per marker:")
    for name, cam in (("K", K), ("Camera(K)", camera), ("Camera(K, dist)", distorted)):
        t = per_call(lambda: planarpose.solve_square_batch(many, 0.05, cam), 1, max(3, repeats // 3)) / M
        print(f"  {name:<44}{t * 1e9:8.1f} ns")


if __name__ == "__main__":
    main()
