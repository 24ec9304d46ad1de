"""Reference values of OpenCV's lens models, for the Rust tests (crates/planarpose/tests/camera_opencv.rs).

    python scripts/make_distortion_fixtures.py            # writes the JSON file below
    python scripts/make_distortion_fixtures.py --check    # regenerates in memory, compares, exits 1 on change

Run once when a lens model or a coefficient group is added; the output is committed as data
(crates/planarpose/tests/data/opencv_distortion.json), so `cargo test` needs neither Python nor
OpenCV. For each coefficient group of OpenCV's model (k1-k3; rational k4-k6; tangential p1/p2;
thin prism s1-s4; tilt tau_x/tau_y; all 14 together) cv2.projectPoints projects camera-frame
points (rvec = tvec = 0) to pixels; for the fisheye model cv2.fisheye.projectPoints does, with and
without its skew alpha, and cv2.fisheye.undistortPoints maps the pixels back. OpenCV computes in
double precision, so the Rust model must reproduce every pixel to ~1e-12 relative.

Conventions the Rust side follows (checked here by assertion, so a change of OpenCV's
behaviour stops this script rather than silently changing the data):
* cv2.projectPoints ignores K[0,1]: the OpenCV groups use a K without skew.
* cv2.fisheye.projectPoints ignores K[0,1] and takes the skew as alpha (relative to fx); the
  Rust fisheye camera takes K with K[0,1] = alpha * fx (as cv2.fisheye.calibrate returns it).
  cv2.fisheye.undistortPoints ignores the skew altogether, so its reference group has alpha = 0.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

try:
    import cv2
except ImportError:  # pragma: no cover
    raise SystemExit("this script needs OpenCV: pip install opencv-python-headless") from None

OUT = pathlib.Path(__file__).resolve().parents[1] / "crates/planarpose/tests/data/opencv_distortion.json"
K = np.array([[812.5, 0.0, 331.25], [0.0, 797.0, 244.75], [0.0, 0.0, 1.0]])
K_FISHEYE = np.array([[291.0, 0.0, 322.5], [0.0, 288.5, 238.25], [0.0, 0.0, 1.0]])
POINTS = 16

#: (name, 14 OpenCV coefficients k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y, vector length)
OPENCV_GROUPS = [
    ("radial_k1_k2_k3", [-0.28, 0.09, 0, 0, -0.015], 5),
    ("rational_k4_k5_k6", [0.41, -0.13, 0, 0, 0.021, 0.66, -0.07, 0.035], 8),
    ("tangential_p1_p2", [0, 0, 2.2e-3, -1.7e-3], 4),
    ("thin_prism_s1_s4", [0, 0, 0, 0, 0, 0, 0, 0, 3.1e-3, -1.2e-3, -2.4e-3, 0.9e-3], 12),
    ("tilt_tau_x_tau_y", [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.021, -0.013], 14),
    (
        "all_14",
        [-0.24, 0.07, 1.3e-3, -0.8e-3, -0.01, 0.05, -0.02, 0.004, 1.5e-3, -0.4e-3, -1.1e-3, 0.3e-3, 0.012, -0.009],
        14,
    ),
]
FISHEYE_D = [0.034, -0.0071, 0.0024, -0.00047]
FISHEYE_ALPHA = 0.0035


def camera_points(rng, max_angle_deg):
    """POINTS camera-frame points (z > 0) up to max_angle_deg off axis, the optical axis first."""
    theta = np.radians(rng.uniform(0, max_angle_deg, POINTS))
    phi = rng.uniform(0, 2 * np.pi, POINTS)
    theta[0] = 0.0
    z = rng.uniform(0.5, 4.0, POINTS)
    r = np.tan(theta) * z
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def opencv_group(rng, name, coeffs, length):
    d = np.array(coeffs + [0.0] * (length - len(coeffs)), dtype=np.float64)
    # About the field of view of the 640 x 480 image of K: up to ~27 degrees off axis.
    X = camera_points(rng, 27.0)
    zero = np.zeros(3)
    px, _ = cv2.projectPoints(X, zero, zero, K, d)
    skewed = K.copy()
    skewed[0, 1] = 2.0
    px_skewed, _ = cv2.projectPoints(X, zero, zero, skewed, d)
    assert np.array_equal(px, px_skewed), "cv2.projectPoints now reads K[0,1]: update the Rust camera"
    return {
        "name": name,
        "model": "opencv",
        "K": K.tolist(),
        "dist": d.tolist(),
        "points": X.tolist(),
        "pixels": px.reshape(-1, 2).tolist(),
    }


def fisheye_group(rng, name, alpha, with_undistort):
    d = np.array(FISHEYE_D)
    X = camera_points(rng, 80.0)
    zero = np.zeros(3)
    px, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), zero, zero, K_FISHEYE, d, alpha=alpha)
    skewed = K_FISHEYE.copy()
    skewed[0, 1] = 3.0
    px_skewed, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), zero, zero, skewed, d, alpha=alpha)
    assert np.array_equal(px, px_skewed), "cv2.fisheye.projectPoints now reads K[0,1]: update the Rust camera"
    K_ours = K_FISHEYE.copy()
    K_ours[0, 1] = alpha * K_FISHEYE[0, 0]
    group = {
        "name": name,
        "model": "fisheye",
        "K": K_ours.tolist(),
        "dist": d.tolist(),
        "alpha": alpha,
        "points": X.tolist(),
        "pixels": px.reshape(-1, 2).tolist(),
    }
    if with_undistort:
        assert alpha == 0.0, "cv2.fisheye.undistortPoints ignores the skew"
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-16)
        und = cv2.fisheye.undistortPoints(px, K_FISHEYE, d, criteria=criteria)
        group["undistorted_opencv"] = und.reshape(-1, 2).tolist()
    return group


def fixtures():
    rng = np.random.default_rng(20240614)
    groups = [opencv_group(rng, *g) for g in OPENCV_GROUPS]
    groups.append(fisheye_group(rng, "fisheye", 0.0, with_undistort=True))
    groups.append(fisheye_group(rng, "fisheye_skew_alpha", FISHEYE_ALPHA, with_undistort=False))
    return {
        "generator": "scripts/make_distortion_fixtures.py",
        "opencv": cv2.__version__,
        "note": "camera-frame points (rvec = tvec = 0) and their pixels by cv2.projectPoints / cv2.fisheye.projectPoints",
        "groups": groups,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    args = ap.parse_args()
    data = fixtures()
    text = json.dumps(data, indent=1) + "\n"
    if args.check:
        old = json.loads(OUT.read_text())
        new = json.loads(text)
        old.pop("opencv", None)
        new.pop("opencv", None)
        if old != new:
            sys.exit(f"{OUT} differs from what this OpenCV ({cv2.__version__}) computes")
        print(f"{OUT} matches OpenCV {cv2.__version__}")
        return
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT} ({len(data['groups'])} groups, OpenCV {cv2.__version__})")


if __name__ == "__main__":
    main()
