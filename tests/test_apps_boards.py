"""Boards of any layout, fused robustly (issue 11 §3): a board pose that survives one wrong
marker (corners in the wrong order, shifted, or a wrong id) and flags it; layout files read
and validated, giving the GridBoard's results on the same image; any layout on any plane;
ChArUco diamonds. Every image is rendered in memory with a known pose."""

from __future__ import annotations

import copy
import csv
import io
import json
import subprocess
import sys
import textwrap

import cv2
import numpy as np
import pytest

import planarpose
from planarpose.apps.boards import BoardSpec, DiamondSpec, LayoutBoard, parse_board
from planarpose.apps.fusion import fit_board, marker_consensus
from planarpose.apps.geometry import compose, pose_error
from planarpose.apps.markers import CSV_FIELDS, MarkerDetector, csv_rows
from planarpose.apps.outputs import json_record
from planarpose.apps.render import board_scene, look_at_pose, markers_scene, render
from planarpose.cli import main

K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])


def rendered_board(board=None, seed=3):
    """The 3x2 GridBoard of tests/test_apps_markers.py at a known pose: (board, R, t, image)."""
    board = board or BoardSpec("grid", (3, 2), marker_length=0.05, separation=0.01)
    R, t = look_at_pose(0.5, 30.0, 40.0, 5.0, centre=(0.08, 0.055, 0.0))
    return board, R, t, render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(seed))


def corrupt(markers, kind: str, index: int):
    """A copy of the detections with one marker made wrong, as detectors get them wrong."""
    markers = copy.deepcopy(markers)
    m = markers[index]
    if kind == "swapped":  # two corners exchanged
        m.corners = m.corners[[1, 0, 2, 3]]
    elif kind == "rotated":  # the marker's orientation misread: corners start one place on
        m.corners = np.roll(m.corners, 1, axis=0)
    elif kind == "shifted":  # corners 20 px off (a neighbouring edge taken for the marker's)
        m.corners = m.corners + [20.0, 0.0]
    elif kind == "wrong_id":  # decoded as the next marker's id: its corners belong elsewhere
        m.id = (m.id + 1) % len(markers)
    return markers


@pytest.mark.parametrize("kind", ["swapped", "rotated", "shifted", "wrong_id"])
@pytest.mark.parametrize("index", [0, 2, 5])
def test_one_wrong_marker_is_rejected_and_the_pose_stays_right(kind, index):
    """Measured on this 3x2 board over the 12 cases: with the wrong marker rejected, 0.10-0.19°
    and 0.06-0.15 %; solving all markers' corners together instead is 4.9-65° and 1.2-30 % off
    (checked below, which keeps this test able to fail)."""
    board, R, t, image = rendered_board()
    det = MarkerDetector((K, None), board=board)
    clean = det.poses(*det.detect(image))
    assert [m.id for m in clean] == list(range(6))
    markers = corrupt(clean, kind, index)
    rec = det.board_pose(image, markers)
    e = pose_error(rec.pose.R, rec.pose.t, R, t)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.0, e
    bad = markers[index]
    assert bad.board_inlier is False and bad.board_rms > det.reject_px
    assert all(m.board_inlier for k, m in enumerate(markers) if k != index)
    assert all(m.board_rms < 1.0 for k, m in enumerate(markers) if k != index)  # pixels
    assert rec.rejected_ids == [bad.id] and len(rec.marker_ids) == 5 and rec.n_points == 20
    # Without the consensus: every corner in one least-squares fit.
    layout = board.marker_corners()
    obj = np.concatenate([layout[m.id] for m in markers])
    img = np.concatenate([m.corners for m in markers])
    naive = planarpose.solve(obj, img, det.camera, refine=True).best
    e_naive = pose_error(naive.R, naive.t, R, t)
    assert e_naive["rotation_deg"] > 0.5 or e_naive["translation_pct"] > 1.0, e_naive


def test_per_marker_residuals_reach_the_json_and_csv_records():
    board, _, _, image = rendered_board()
    det = MarkerDetector((K, None), board=board)
    rec = det.analyse(image, "board.png")
    rec.markers = corrupt(rec.markers, "shifted", 3)
    rec.board = det.board_pose(image, rec.markers)
    data = json.loads(json.dumps(json_record(rec)))
    assert [m["board_inlier"] for m in data["markers"]] == [True, True, True, False, True, True]
    assert data["markers"][3]["board_rms"] == pytest.approx(20.0, abs=1.0)  # the 20 px shift
    assert data["board"]["rejected_ids"] == [3] and data["board"]["inlier_bound_px"] == 3.0
    rows = csv_rows(data)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    read = list(csv.DictReader(io.StringIO(buffer.getvalue())))
    assert [r["board_inlier"] for r in read] == ["True"] * 3 + ["False"] + ["True"] * 2
    assert float(read[3]["board_rms_px"]) > 15 and float(read[0]["board_rms_px"]) < 1


def layout_of(board: BoardSpec) -> dict:
    return {str(i): c[:, :2].tolist() for i, c in board.marker_corners().items()}


def test_a_layout_file_gives_the_gridboard_results(tmp_path):
    """The GridBoard's own corners written as a layout (YAML, JSON, list form): the same image
    gives the same board pose, inliers and residuals, and per-marker poses equal to rounding."""
    board, R, t, image = rendered_board()
    grid = MarkerDetector((K, None), board=board).analyse(image)
    corners = layout_of(board)
    yaml_text = "type: layout\ndictionary: DICT_6X6_250\nmarkers:\n" + "".join(
        f"  {i}: {json.dumps(c)}\n" for i, c in corners.items()
    )
    files = {
        "board.yaml": yaml_text,
        "board.json": json.dumps({"type": "layout", "markers": corners}),
        "list.yml": "type: layout\nmarkers:\n"
        + "".join(f"  - id: {i}\n    corners: {json.dumps(c)}\n" for i, c in corners.items()),
    }
    for name, content in files.items():
        (tmp_path / name).write_text(content)
        spec = parse_board(str(tmp_path / name))
        assert isinstance(spec, LayoutBoard) and spec.marker_count() == 6
        rec = MarkerDetector((K, None), board=str(tmp_path / name)).analyse(image)
        assert rec.board.kind == "layout"
        assert planarpose.rotation_angle(rec.board.pose.R, grid.board.pose.R) < 1e-9, name
        assert np.allclose(rec.board.pose.t, grid.board.pose.t, rtol=1e-9, atol=0), name
        assert rec.board.marker_ids == grid.board.marker_ids and rec.board.n_points == grid.board.n_points
        for a, b in zip(rec.markers, grid.markers):
            assert a.id == b.id and a.board_inlier and b.board_inlier
            assert a.board_rms == pytest.approx(b.board_rms, rel=1e-6)
            # OpenCV's float32 board corners make the layout's sides 0.04 to 2e-8 relative.
            assert planarpose.rotation_angle(a.candidates[0].R, b.candidates[0].R) < 1e-6
            assert np.allclose(a.candidates[0].t, b.candidates[0].t, rtol=1e-6)
            assert a.board_error["rotation_deg"] == pytest.approx(b.board_error["rotation_deg"], abs=1e-4)
    e = pose_error(grid.board.pose.R, grid.board.pose.t, R, t)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.0


def test_any_layout_of_markers_of_several_sizes():
    """Seven markers of three sizes scattered on a sheet (no grid): the board pose within 0.5°
    and 1 % of the truth, each marker posed with its own side."""
    placements = [(3, 0.0, 0.0, 0.06), (17, 0.09, 0.01, 0.04), (8, 0.15, 0.06, 0.03), (40, 0.02, 0.09, 0.04)]
    placements += [(22, 0.08, 0.08, 0.05), (5, 0.16, 0.12, 0.03), (31, 0.0, 0.15, 0.03)]
    scene = markers_scene("DICT_6X6_250", placements, units_per_px=0.0005, margin=0.01)
    layout = {mid: [[x, y], [x + s, y], [x + s, y + s], [x, y + s]] for mid, x, y, s in placements}
    board = LayoutBoard(layout)
    R, t = look_at_pose(0.55, 35.0, 120.0, 20.0, centre=(0.095, 0.09, 0.0))
    image = render(scene, K, R, t, (640, 480), rng=np.random.default_rng(11))
    rec = MarkerDetector((K, None), board=board).analyse(image)
    assert sorted(m.id for m in rec.markers) == sorted(layout)
    assert rec.board.rejected_ids == []
    e = pose_error(rec.board.pose.R, rec.board.pose.t, R, t)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.0, e
    for m in rec.markers:
        side = dict((p[0], p[3]) for p in placements)[m.id]
        assert board.marker_side(m.id) == pytest.approx(side)
        _, t_m = board.marker_pose(m.id, R, t)
        assert np.linalg.norm(m.candidates[0].t - t_m) < 0.02 * np.linalg.norm(t_m)  # its own scale
    # One of them decoded with another layout id: rejected, pose unchanged.
    markers = copy.deepcopy(rec.markers)
    markers[1].id = 31 if markers[1].id != 31 else 3
    det = MarkerDetector((K, None), board=board)
    again = det.board_pose(image, markers)
    assert markers[1].board_inlier is False
    e = pose_error(again.pose.R, again.pose.t, R, t)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.0, e


def test_a_layout_on_any_plane_is_fused_exactly():
    """A layout on a tilted plane in 3D (board units are any), with one wrong marker: the
    consensus and the fit recover the pose to rounding from exact corners."""
    grid = BoardSpec("grid", (4, 3), marker_length=0.04, separation=0.01)
    R_plane = planarpose.rodrigues([0.4, -0.3, 0.2])
    layout = {i: [list(R_plane @ p + [1.0, 2.0, 3.0]) for p in c] for i, c in grid.marker_corners().items()}
    board = LayoutBoard(layout)
    camera = planarpose.Camera(K, [-0.1, 0.02, 0, 0, 0])
    obj = np.stack(list(board.markers.values()))
    # Seen from behind its z axis, 0.5 units away, the centroid slightly off the optical axis.
    R_true, t_true = compose(planarpose.rodrigues([2.8, 0.3, -0.2]), [0.01, -0.02, 0.5], np.eye(3), -obj.mean((0, 1)))
    img = camera.project_points(obj.reshape(-1, 3), R_true, t_true).reshape(-1, 4, 2)
    assert np.all(np.isfinite(img)) and np.all((img > 0) & (img < 640))
    img[7] = img[7, [3, 2, 1, 0]]  # mirrored corner order
    consensus = marker_consensus(camera, obj, img, 3.0)
    assert consensus.inliers.tolist() == [k != 7 for k in range(12)]
    fit = fit_board(camera, obj, img, consensus.inliers)
    assert planarpose.rotation_angle(fit.refined.best.R, R_true) < 1e-9
    assert np.linalg.norm(fit.refined.best.t - t_true) < 1e-9 * np.linalg.norm(t_true)
    assert fit.marker_rms[7] > 3.0 and np.all(np.delete(fit.marker_rms, 7) < 1e-6)
    assert not fit.marker_inliers[7] and fit.n_points == 44


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, 1]]\n", "marker 0: expected 4 corners"),
        ("type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, 0], [0, 1]]\n", "marker 0: corners 1 and 2 coincide"),
        (
            "type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [0, 1], [1, 1]]\n",
            "marker 0: its corners do not form a convex",
        ),
        ("type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [2, 0], [0, 1]]\n", "marker 0"),
        (
            "type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, 1], [0, 1]]\n  1: [[2, 0], [2, 1], [3, 1], [3, 0]]\n",
            "marker 1: its corners go round the other way",
        ),
        (
            "type: layout\nmarkers:\n  0: [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]\n"
            "  1: [[2, 0, 0], [3, 0, 0], [3, 1, 0.5], [2, 1, 0]]\n",
            "not coplanar",
        ),
        (
            "type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, 1], [0, 1]]\n  0: [[2, 0], [3, 0], [3, 1], [2, 1]]\n",
            "duplicate key",
        ),
        (
            "type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, 1], [0, 1]]\n  00: [[2, 0], [3, 0], [3, 1], [2, 1]]\n",
            "marker 0 is given twice",
        ),
        (
            "type: layout\nmarkers:\n  - id: 4\n    corners: [[0, 0], [1, 0], [1, 1], [0, 1]]\n"
            "  - id: 4\n    corners: [[2, 0], [3, 0], [3, 1], [2, 1]]\n",
            "marker 4 is given twice",
        ),
        ("type: layout\nmarkers:\n  x: [[0, 0], [1, 0], [1, 1], [0, 1]]\n", "marker id 'x' must be an integer"),
        ("type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, a], [0, 1]]\n", "marker 0: corner 2 must be a number"),
        ("type: layout\nmarkers:\n  0: [[0, 0], [1, 0], [1, true], [0, 1]]\n", "marker 0: corner 2 must be a number"),
        (
            "type: layout\nmarkers:\n  300: [[0, 0], [1, 0], [1, 1], [0, 1]]\n",
            "uses marker id 300, but the dictionary has 250",
        ),
        ("type: layout\nmarkers: []\n", "needs markers"),
        ("type: layout\nmarker: {}\n", "unknown board entry 'marker'"),
        (
            "type: layout\nmarker_length: -1\nmarkers:\n  0: [[0, 0], [1, 0], [1, 1], [0, 1]]\n",
            "marker_length must be positive",
        ),
        ("type: diamond\nsquare_length: 0.02\nmarker_length: 0.04\n", "square_length > marker_length"),
        ("type: diamond\nsquare_length: 0.04\nmarker_length: 0.02\nids: [1, 2]\n", "4 marker ids"),
    ],
)
def test_bad_layout_files_are_refused_naming_the_problem(tmp_path, content, message):
    path = tmp_path / "board.yml"
    path.write_text(content)
    with pytest.raises(planarpose.PlanarPoseError, match=message):
        MarkerDetector((K, None), board=str(path))
    # The command line says the same in one line, exit 2.
    image = tmp_path / "x.png"
    cv2.imwrite(str(image), np.full((50, 50), 255, np.uint8))
    assert main(["markers", str(image), "--camera", "700,700,319.5,239.5", "--board", str(path)]) == 2


def test_json_layout_with_a_duplicate_key_is_refused(tmp_path):
    path = tmp_path / "board.json"
    path.write_text('{"type": "layout", "markers": {"1": [[0,0],[1,0],[1,1],[0,1]], "1": [[2,0],[3,0],[3,1],[2,1]]}}')
    with pytest.raises(planarpose.PlanarPoseError, match="duplicate key '1'"):
        parse_board(str(path))


def rendered_diamond(spec: DiamondSpec, seed=1):
    R, t = look_at_pose(0.45, 30.0, 20.0, 10.0, centre=(1.5 * spec.square_length, 1.5 * spec.square_length, 0.0))
    image = render(board_scene(spec, px_per_marker=60), K, R, t, (640, 480), rng=np.random.default_rng(seed))
    return image, compose(R, t, *spec.diamond_in_board())


def test_diamond_pose_with_both_candidates(tmp_path, capsys):
    """A rendered ChArUco diamond (ids 45, 68, 28, 74): OpenCV finds it, both candidates of its
    centre square come back, the best within 0.5° and 1 % of the truth (measured 0.10°, 0.006 %)."""
    spec = parse_board("diamond:0.04:0.024:45,68,28,74")
    assert isinstance(spec, DiamondSpec) and spec.ids == (45, 68, 28, 74)
    image, (R_true, t_true) = rendered_diamond(spec)
    rec = MarkerDetector((K, None), board=spec, refine=True).analyse(image)
    assert rec.status == "ok" and sorted(m.id for m in rec.markers) == [28, 45, 68, 74]
    assert len(rec.diamonds) == 1
    d = rec.diamonds[0]
    assert d.ids == [45, 68, 28, 74] and len(d.candidates) == 2
    assert d.candidates[0].rms <= d.candidates[1].rms and d.ambiguity > 1
    e = pose_error(d.candidates[0].R, d.candidates[0].t, R_true, t_true)
    assert e["rotation_deg"] < 0.5 and e["translation_pct"] < 1.0, e
    assert pose_error(d.refined.R, d.refined.t, R_true, t_true)["rotation_deg"] < 0.5
    other = pose_error(d.candidates[1].R, d.candidates[1].t, R_true, t_true)
    assert other["rotation_deg"] > 5  # the other branch of the ambiguity, not a copy
    # Another diamond's ids: none found. Every diamond: the same one.
    assert MarkerDetector((K, None), board="diamond:0.04:0.024:1,2,3,4").analyse(image).status == "no_diamonds"
    assert len(MarkerDetector((K, None), board="diamond:0.04:0.024").analyse(image).diamonds) == 1
    # The command line: the diamond in the JSON record and one CSV row.
    path = tmp_path / "diamond.png"
    cv2.imwrite(str(path), image)
    out = tmp_path / "out"
    args = ["markers", str(path), "--camera", "700,700,319.5,239.5", "--board", "diamond:0.04:0.024:45,68,28,74"]
    assert main([*args, "--json", "--out", str(out), "--no-progress"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["diamonds"][0]["ids"] == [45, 68, 28, 74]
    assert np.allclose(record["diamonds"][0]["candidates"][0]["t"], d.candidates[0].t, rtol=1e-6)
    rows = list(csv.DictReader(io.StringIO((out / "markers.csv").read_text())))
    assert [r["id"] for r in rows] == ["28", "45", "68", "74", "45_68_28_74"]


def test_markers_command_with_a_layout_board_reports_residuals(tmp_path, capsys):
    board, _, _, image = rendered_board()
    path = tmp_path / "board.png"
    cv2.imwrite(str(path), image)
    layout = tmp_path / "layout.json"
    layout.write_text(json.dumps({"type": "layout", "markers": layout_of(board)}))
    args = ["markers", str(path), "--camera", "700,700,319.5,239.5", "--board", str(layout), "--json", "--no-progress"]
    assert main([*args, "--reject-px", "2"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["board"]["kind"] == "layout" and record["board"]["rejected_ids"] == []
    assert record["board"]["inlier_bound_px"] == 2.0
    assert all(m["board_inlier"] and m["board_rms"] < 1.0 for m in record["markers"])
    assert main([*args, "--reject-px", "0"]) == 2
    assert "--reject-px: must be > 0" in capsys.readouterr().err


def test_the_fusion_needs_no_opencv():
    """The consensus and the fit are numpy and the core only: they run where cv2 is missing."""
    script = textwrap.dedent(
        """
        import sys
        sys.modules["cv2"] = None  # import cv2 now raises ImportError
        import numpy as np, planarpose
        from planarpose.apps.fusion import fit_board, marker_consensus
        camera = planarpose.Camera([[700.0, 0, 320], [0, 700.0, 240], [0, 0, 1]])
        square = planarpose.square_object_points(0.05)
        obj = np.stack([square + [0.07 * k, 0.0, 0.0] for k in range(4)])
        R, t = planarpose.rodrigues([0.3, 0.2, 0.1]), np.array([-0.1, 0.0, 0.6])
        img = camera.project_points(obj.reshape(-1, 3), R, t).reshape(4, 4, 2)
        img[2] += 25.0
        c = marker_consensus(camera, obj, img, 3.0)
        fit = fit_board(camera, obj, img, c.inliers)
        print(c.inliers.tolist(), planarpose.rotation_angle(fit.refined.best.R, R) < 1e-9)
        """
    )
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == "[True, True, False, True] True", r.stderr


def test_a_fisheye_camera_goes_through_the_whole_fusion():
    """The applications take any camera model the core has: a fisheye calibration (inline here)
    becomes the detector's camera, and the consensus and the fit work through its projection."""
    det = MarkerDetector("fisheye:420,420,319.5,239.5,0.05,-0.01,0.002,-0.0005", board="grid:4x3:0.04:0.01")
    assert det.camera.model == "fisheye"
    obj = np.stack(list(det.board.marker_corners().values()))
    R_true, t_true = compose(planarpose.rodrigues([2.6, 0.5, -0.3]), [0.02, 0.01, 0.35], np.eye(3), -obj.mean((0, 1)))
    img = det.camera.project_points(obj.reshape(-1, 3), R_true, t_true).reshape(-1, 4, 2)
    img[4] += [0.0, 30.0]
    consensus = marker_consensus(det.camera, obj, img, det.reject_px)
    fit = fit_board(det.camera, obj, img, consensus.inliers)
    assert fit.marker_inliers.tolist() == [k != 4 for k in range(12)]
    assert planarpose.rotation_angle(fit.refined.best.R, R_true) < 1e-9
    assert np.linalg.norm(fit.refined.best.t - t_true) < 1e-9 * np.linalg.norm(t_true)
