"""Issue 10 from the command line and the applications: covariances in the JSON of ``solve`` and
``markers`` (``--covariance [--sigma-px S]``), ``track --smooth --plot --truth`` on a rendered
video with ground truth, and ``template`` on ``planarpose.solve_ransac`` (its inlier counts in
the records)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

import planarpose  # noqa: E402
from planarpose.apps.boards import BoardSpec  # noqa: E402
from planarpose.apps.media import VideoOutput  # noqa: E402
from planarpose.apps.render import Motion, PlanarScene, board_scene, look_at_pose, moving_marker_frames, render  # noqa: E402
from planarpose.apps.template import TemplateMatcher  # noqa: E402
from planarpose.apps.video import read_truth_csv, write_truth_csv  # noqa: E402
from planarpose.cli import main  # noqa: E402

K = np.array([[700.0, 0, 319.5], [0, 700.0, 239.5], [0, 0, 1]])


def run(argv) -> int:
    return main([str(a) for a in argv])


@pytest.fixture
def camera_file(tmp_path):
    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps({"camera_matrix": K.tolist(), "distortion_coefficients": [0, 0, 0, 0, 0]}))
    return cam


def one_line_error(capsys, text):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0] and "Traceback" not in err[0], err


def test_solve_covariance_json_is_the_api_covariance(tmp_path, camera_file, capsys):
    rng = np.random.default_rng(1)
    R, t = planarpose.rodrigues([np.pi * 0.9, 0.2, 0.1]), np.array([0.01, -0.02, 0.6])
    obj = rng.uniform(-0.1, 0.1, (12, 2))
    img = planarpose.Camera(K).project_points(obj, R, t) + rng.normal(0, 0.5, (12, 2))
    np.savetxt(tmp_path / "obj.csv", obj, delimiter=",")
    np.savetxt(tmp_path / "img.csv", img, delimiter=",")
    args = ["solve", "--camera", camera_file, "--object", tmp_path / "obj.csv", "--image", tmp_path / "img.csv"]
    assert run([*args, "--covariance", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    api = planarpose.solve(obj, img, K, refine=True, covariance=True)
    assert doc["sigma_px"] is None  # estimated from the residuals
    for c, a in zip(doc["candidates"], api):
        assert np.allclose(c["covariance"], a.covariance, rtol=1e-12, atol=0)
        assert np.allclose(c["t"], a.t, rtol=1e-12)
    assert run([*args, "--covariance", "--sigma-px", "0.5"]) == 0
    assert "std rvec" in capsys.readouterr().out
    # Without --covariance the JSON is unchanged.
    assert run([*args, "--json"]) == 0
    assert "covariance" not in json.loads(capsys.readouterr().out)["candidates"][0]
    # A square: four corners cannot estimate the noise.
    np.savetxt(tmp_path / "sq.csv", img[:4], delimiter=",")
    sq = ["solve", "--camera", camera_file, "--image", tmp_path / "sq.csv", "--square", "0.05"]
    assert run([*sq, "--covariance"]) == 2
    one_line_error(capsys, "--covariance needs --sigma-px S")
    assert run([*sq, "--sigma-px", "0.5"]) == 2
    one_line_error(capsys, "--sigma-px is used only with --covariance")


def test_markers_covariance_in_the_json_records(tmp_path, camera_file, capsys):
    board = BoardSpec("grid", (2, 1), marker_length=0.05, separation=0.01)
    R, t = look_at_pose(0.5, 25.0, 10.0, 0.0, centre=(0.055, 0.025, 0))
    image = tmp_path / "a.png"
    cv2.imwrite(str(image), render(board_scene(board), K, R, t, (640, 480), rng=np.random.default_rng(5)))
    base = ["markers", image, "--camera", camera_file, "--board", "grid:2x1:0.05:0.01", "--json", "--no-progress"]
    assert run([*base, "--covariance", "--sigma-px", "0.3"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["markers"]) == 2
    for m in doc["markers"]:
        for c in m["candidates"]:
            cov = np.array(c["covariance"])
            assert cov.shape == (6, 6) and np.allclose(cov, cov.T) and np.linalg.eigvalsh(cov).min() > 0
    assert np.array(doc["board"]["pose"]["covariance"]).shape == (6, 6)
    assert run(base) == 0
    plain = json.loads(capsys.readouterr().out)
    assert "covariance" not in plain["markers"][0]["candidates"][0] and "covariance" not in plain["board"]["pose"]
    assert run([*base, "--covariance"]) == 2
    one_line_error(capsys, "--covariance needs --sigma-px S")


def rendered_clip(tmp_path, frames=40, stop=25):
    """An MJPG clip of one 5 cm marker at constant velocity, then at rest, and its truth CSV."""
    axis = np.array([0.2, 0.3, 1.0]) / np.linalg.norm([0.2, 0.3, 1.0])
    motion = Motion(
        planarpose.rodrigues([np.pi, 0, 0]) @ planarpose.rodrigues([0.2, -0.3, 0.1]),
        [-0.08, 0.02, 0.5],
        np.radians(40.0) * axis,
        [0.08, 0.0, 0.0],
        stop=stop / 30.0,
    )
    clip = tmp_path / "clip.avi"
    out = VideoOutput(clip, fps=30.0)
    truth = []
    for f, image, R, t in moving_marker_frames(motion, frames, K, corner_noise_px=0.3, supersample=2, seed=3):
        out.write(image)
        truth.append((f, R, t))
    out.close()
    write_truth_csv(tmp_path / "truth.csv", truth)
    return clip, tmp_path / "truth.csv", truth


def test_track_smooth_plot_truth_end_to_end(tmp_path, camera_file, capsys):
    clip, truth_csv, truth = rendered_clip(tmp_path)
    read = read_truth_csv(truth_csv)
    assert sorted(read) == list(range(40))
    assert np.degrees(planarpose.rotation_angle(planarpose.rodrigues(read[7][0]), truth[7][1])) < 1e-9
    out = tmp_path / "out"
    plot = tmp_path / "track.png"
    argv = ["track", clip, "--camera", camera_file, "--marker-length", "0.05", "--sigma-px", "0.3", "--no-progress"]
    assert run([*argv, "--smooth", "--plot", plot, "--truth", truth_csv, "--out", out, "--json", "--no-video"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(records) == 40 and all(len(r["markers"]) == 1 for r in records)
    statuses = [r["markers"][0]["smoothed"]["status"] for r in records]
    assert statuses[0] == "started" and statuses.count("fused") >= 30
    assert np.array(records[5]["markers"][0]["smoothed"]["covariance"]).shape == (6, 6)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "track.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 40 and rows[3]["smoothed_status"] in ("fused", "rejected", "restarted")
    assert float(rows[3]["smoothed_t_z"]) == pytest.approx(records[3]["markers"][0]["smoothed"]["t"][2])

    # The smoothed track jitters less around the truth than the raw one while moving.
    def jitter(key):
        e = [np.array(r["markers"][0][key]["t"]) - t for r, (_, _, t) in zip(records[5:25], truth[5:25])]
        return np.sqrt(np.mean(np.sum(np.diff(e, axis=0) ** 2, axis=1)))

    assert jitter("smoothed") < 0.7 * jitter("pose")
    # Without --smooth the records have no smoothed pose.
    assert run([*argv, "--json"]) == 0
    assert "smoothed" not in json.loads(capsys.readouterr().out.splitlines()[0])["markers"][0]
    # Usage errors, one line each.
    assert run([*argv, "--truth", truth_csv]) == 2
    one_line_error(capsys, "--truth is used only with --plot")
    other = clip.with_name("other.avi")
    other.write_bytes(clip.read_bytes())
    assert run(["track", clip, other, *argv[2:], "--plot", plot]) == 2
    one_line_error(capsys, "--plot draws one video's track; 2 videos were given")
    assert run([*argv, "--plot", truth_csv]) == 2
    one_line_error(capsys, "the plot is a PNG file")


def test_template_pose_through_solve_ransac_reports_its_consensus():
    """A random texture seen at a known pose: the ratio-test matches hold outliers, the robust
    pose finds the truth and the record counts matches and inliers."""
    rng = np.random.default_rng(4)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (300, 400)).astype(np.uint8), (0, 0), 2.0)
    texture = cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX)
    scene = PlanarScene(texture, 0.4 / 400)  # 40 cm wide
    R, t = look_at_pose(0.8, 30.0, 20.0, 10.0, centre=(0.2, 0.15, 0))
    image = render(scene, K, R, t, (640, 480), rng=rng)
    matcher = TemplateMatcher(texture, (0.4, 0.3), (K, None))
    rec = matcher.pose(image, "synthetic")
    err = np.degrees(planarpose.rotation_angle(rec.pose.R, R))
    print(f"\ntemplate: {rec.n_inliers} of {rec.n_matches} matches, {rec.iterations} draws, {err:.3f} deg")
    assert err < 0.2 and np.linalg.norm(rec.pose.t - t) < 2e-3 * np.linalg.norm(t)
    assert 30 <= rec.n_inliers <= rec.n_matches and rec.inlier_ratio == rec.n_inliers / rec.n_matches
    assert rec.iterations >= 1 and len(rec.object_points) == rec.n_inliers
    # The homography maps template pixels to the image: its inliers' pixels within the threshold.
    t_px = rec.object_points[:, :2] / matcher.scale - 0.5
    mapped = cv2.perspectiveTransform(t_px.reshape(-1, 1, 2), rec.homography).reshape(-1, 2)
    assert np.median(np.linalg.norm(mapped - rec.image_points, axis=1)) < 1.0
