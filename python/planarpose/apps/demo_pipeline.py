"""The whole marker pipeline on embedded data, with ground truth.

A 4×3 GridBoard of DICT_6X6_250 markers (40 mm, 10 mm apart) is rendered with a known camera
(800×600, f = 800 px, no distortion) at a known pose, with mild blur and seeded noise (no
downloaded files). OpenCV detects the markers; planarpose estimates both IPPE candidates of
every marker, refines them, and computes the board pose from all markers.
Everything is compared with the ground truth; a table goes to ``stream`` and, with ``out_dir``,
an annotated PNG and a JSON summary are written.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TextIO

import numpy as np

import planarpose

from .boards import BoardSpec
from .draw import draw_marker_record
from .geometry import pose_error, rotation_deg
from .markers import MarkerDetector
from .media import write_image
from .outputs import OutputError, json_record, write_text_atomic
from .render import board_scene, look_at_pose, marker_truth, render

SEED = 20140101
IMAGE_SIZE = (800, 600)


def scene():
    """(board, camera, R, t) of the demo."""
    board = BoardSpec("grid", (4, 3), marker_length=0.04, separation=0.01, dictionary="DICT_6X6_250")
    K = np.array([[800.0, 0.0, 399.5], [0.0, 800.0, 299.5], [0.0, 0.0, 1.0]])
    w, h = board.extent()
    R, t = look_at_pose(
        0.55, tilt_deg=35.0, tilt_axis_deg=25.0, roll_deg=12.0, centre=(w / 2, h / 2, 0.0), offset=(0.02, -0.01)
    )
    return board, planarpose.Camera(K), R, t


def run(out_dir: Path | None = None, stream: TextIO | None = None) -> dict:
    """Renders, detects, estimates and checks; returns the summary dict (also written as JSON)."""
    stream = stream if stream is not None else sys.stdout
    board, cam, R, t = scene()
    img = render(
        board_scene(board), cam.K, R, t, IMAGE_SIZE, blur_sigma=0.7, noise_sigma=2.0, rng=np.random.default_rng(SEED)
    )
    det = MarkerDetector(cam, board=board, refine=True)
    rec = det.analyse(img, "demo (synthetic)")
    truth = marker_truth(board, R, t)

    rows = []
    for m in rec.markers:
        Rg, tg = truth[m.id]
        ippe = pose_error(m.candidates[0].R, m.candidates[0].t, Rg, tg)
        alt = rotation_deg(m.candidates[1].R, Rg)
        row = {
            "id": m.id,
            "ambiguity": m.ambiguity,
            "rms_px": m.candidates[0].rms,
            "ippe_rot_deg": ippe["rotation_deg"],
            "ippe_trans_pct": ippe["translation_pct"],
            "other_rot_deg": alt,
            "right_branch": ippe["rotation_deg"] <= alt,
        }
        if m.refined is not None:
            ref = pose_error(m.refined.R, m.refined.t, Rg, tg)
            row.update(refined_rot_deg=ref["rotation_deg"], refined_trans_pct=ref["translation_pct"])
        rows.append(row)
    board_err = pose_error(rec.board.pose.R, rec.board.pose.t, R, t) if rec.board else None
    board_ippe = pose_error(rec.board.initial[0].R, rec.board.initial[0].t, R, t) if rec.board else None

    def p(s=""):
        print(s, file=stream)

    p(
        "planarpose demo: synthetic 4x3 ArUco GridBoard (DICT_6X6_250, 40 mm markers), "
        f"{IMAGE_SIZE[0]}x{IMAGE_SIZE[1]}, f = 800 px, seed {SEED}"
    )
    p(f"detected {len(rec.markers)} of {len(board.marker_corners())} markers")
    p()
    has_ref = any("refined_rot_deg" in r for r in rows)
    head = f"{'id':>3} {'rms px':>7} {'ambig':>7} {'IPPE rot°':>10} {'IPPE t%':>8} {'other rot°':>10}"
    if has_ref:
        head += f" {'refined rot°':>12} {'refined t%':>10}"
    p(head)
    for r in rows:
        line = (
            f"{r['id']:>3} {r['rms_px']:>7.3f} {r['ambiguity']:>7.1f} {r['ippe_rot_deg']:>10.2f} "
            f"{r['ippe_trans_pct']:>8.2f} {r['other_rot_deg']:>10.2f}"
        )
        if has_ref:
            line += (
                f" {r.get('refined_rot_deg', float('nan')):>12.2f} {r.get('refined_trans_pct', float('nan')):>10.2f}"
            )
        p(line + ("" if r["right_branch"] else "   <- best RMS is the wrong branch"))
    p()
    if rec.board is not None and board_err and board_ippe:
        p(
            f"board pose from {rec.board.n_points} corners of {len(rec.board.marker_ids)} markers: "
            f"IPPE {board_ippe['rotation_deg']:.3f}°, {board_ippe['translation_pct']:.3f}%; "
            "refined "
            f"{board_err['rotation_deg']:.3f}°, {board_err['translation_pct']:.3f}%, "
            f"rms {rec.board.pose.rms:.3f} px"
        )
    summary = {
        "markers_detected": len(rec.markers),
        "markers_total": len(board.marker_corners()),
        "right_branch": sum(r["right_branch"] for r in rows),
        "median_ippe_rot_deg": float(np.median([r["ippe_rot_deg"] for r in rows])) if rows else None,
        "max_ippe_rot_deg_right_branch": max((r["ippe_rot_deg"] for r in rows if r["right_branch"]), default=None),
        "board_rot_deg": board_err["rotation_deg"] if board_err else None,
        "board_trans_pct": board_err["translation_pct"] if board_err else None,
        "board_rms_px": rec.board.pose.rms if rec.board else None,
        "markers": rows,
    }
    if out_dir is not None:
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {out} is a file, not a folder")
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot create the output folder {out}: {e.strerror or e}") from None
        png = out / "demo_markers.png"
        write_image(png, draw_marker_record(img, rec, cam))
        write_text_atomic(out / "demo_markers.json", json.dumps(json_record(summary), indent=2) + "\n")
        summary["image"] = str(png)
        p(f"wrote {png}")
    return summary


if __name__ == "__main__":  # pragma: no cover
    run(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
