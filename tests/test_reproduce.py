"""Tests of `planarpose reproduce` (python/planarpose/experiments): outputs, determinism,
caching, the simulation's geometry, and one of the paper's claims on seeded data."""

from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np
import pytest

from planarpose.experiments import cli
from planarpose.experiments import methods as mth
from planarpose.experiments.experiments import EXPERIMENTS, HDZH_DLT, IPPE_HO
from planarpose.experiments.report import CSV_COLUMNS
from planarpose.experiments.simulation import COS_MAX_TILT, ambiguity_d, generate, psi_max, rodrigues, sample_poses

TINY = ["--trials", "3", "--seed", "11", "--timing-configs", "2", "--no-progress"]
STATUSES = {"confirmed", "partly confirmed", "not confirmed", "not tested"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert cli.main(["--out", str(out), "--jobs", "2", *TINY]) == 0
    return out


def _load(out):
    return json.loads((out / "results.json").read_text())


def _stats(doc):
    return {name: [pv["stats"] for pv in res["per_value"]] for name, res in doc["experiments"].items()}


def test_every_output_exists_and_is_well_formed(run_dir):
    doc = _load(run_dir)
    assert set(doc) >= {"run", "experiments", "timing", "timing_ratios", "claims"}
    assert list(doc["experiments"]) == list(EXPERIMENTS)
    with open(run_dir / "results.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == CSV_COLUMNS
        rows = list(reader)
    expected = sum(len(r["per_value"]) * len(r["methods"]) * 2 for r in doc["experiments"].values())
    assert len(rows) == expected > 0
    assert {r["metric"] for r in rows} == {"rotation_deg", "translation_pct"}
    for name, res in doc["experiments"].items():
        assert res["trials"] == 3
        for pv in res["per_value"]:
            for lab in res["methods"]:
                s = pv["stats"][lab]["rot"]
                assert s["count"] + s["failures"] == 3
        png = (run_dir / f"{name}.png").read_bytes()
        assert png[:8] == PNG_MAGIC and len(png) > 1000
    for fig in ("figure1", "figure2", "figure3", "figure4", "figure5", "figure14"):
        assert (run_dir / f"{fig}.png").read_bytes()[:8] == PNG_MAGIC
    assert doc["timing"]["grid"] == [4, 6, 10, 60, 160, 340, 500, 700]
    assert "IPPE+HO" in doc["timing"]["median_ms"]
    assert {"OpenCV IPPE", "OpenCV EPnP", "OpenCV SQPnP"} <= set(doc["timing"]["methods"])
    with open(run_dir / "timing.csv", newline="") as fh:
        assert next(csv.reader(fh)) == ["method", "n", "median_ms", "q25_ms", "q75_ms", "configs"]
    claims = doc["claims"]
    assert len(claims) >= 30
    for c in claims:
        assert c["status"] in STATUSES and c["claim"] and c["test"] and c["evidence"]
    md = (run_dir / "report.md").read_text()
    html = (run_dir / "report.html").read_text()
    assert "## Claims" in md and 'id="claims"' in html
    for name in EXPERIMENTS:
        assert f"## {name}\n" in md and f'id="{name.lower()}"' in html
        assert f"]({name}.png)" in md and f'src="{name}.png"' in html
    for c in claims:
        assert f"| {c['id']} |" in md
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    table = (run_dir / "CLAIMS_TABLE.md").read_text()
    assert all(f"| {c['id']} |" in table for c in claims)


def test_second_run_recomputes_nothing(run_dir):
    before = _stats(_load(run_dir))
    assert cli.main(["--out", str(run_dir), "--jobs", "2", *TINY]) == 0
    doc = _load(run_dir)
    assert doc["run"]["computed_chunks"] == 0
    assert all(doc["run"]["from_cache"].values())
    assert _stats(doc) == before


def test_an_interrupted_experiment_resumes_from_its_chunks(tmp_path):
    """Without an experiment's final cache entry (as after an interruption) the finished chunks
    are read back, nothing is recomputed and the statistics are unchanged."""
    args = ["--out", str(tmp_path), "--jobs", "1", "--only", "E12", "--no-timing", *TINY]
    assert cli.main(args) == 0
    first = _load(tmp_path)
    assert first["run"]["computed_chunks"] == len(EXPERIMENTS["E12"].values)
    before = _stats(first)["E12"]
    (tmp_path / "cache" / "E12.json").unlink()
    assert cli.main(args) == 0
    doc = _load(tmp_path)
    assert doc["run"]["computed_chunks"] == 0 and not doc["run"]["from_cache"]["E12"]
    assert _stats(doc)["E12"] == before


def test_same_seed_same_statistics_whatever_the_number_of_workers(run_dir, tmp_path):
    only = ["E1", "E12", "E24"]
    assert cli.main(["--out", str(tmp_path), "--jobs", "1", "--only", *only, "--no-timing", *TINY]) == 0
    again, first = _stats(_load(tmp_path)), _stats(_load(run_dir))
    assert list(again) == only
    for name in only:
        assert again[name] == first[name]
    other = tmp_path / "other_seed"
    assert (
        cli.main(
            [
                "--out",
                str(other),
                "--jobs",
                "1",
                "--only",
                "E12",
                "--no-timing",
                "--trials",
                "3",
                "--seed",
                "12",
                "--no-progress",
            ]
        )
        == 0
    )
    assert _stats(_load(other))["E12"] != first["E12"]


def test_psi_max_puts_the_tilt_at_80_degrees():
    rng = np.random.default_rng(5)
    r, t = sample_poses(rng, 2000, 800.0)
    ray = t / np.linalg.norm(t, axis=1, keepdims=True)
    normal = r[:, :, 2]
    tilt = np.degrees(np.arccos(np.abs(np.sum(normal * ray, axis=1))))
    assert tilt.max() <= 80.0 + 1e-9 and tilt.max() > 75.0
    q = rng.uniform(-1, 1, (500, 2))
    axis = np.column_stack([q / np.linalg.norm(q, axis=1, keepdims=True), np.zeros(500)])
    pm = psi_max(ray[:500], axis)
    n_at = rodrigues(axis, pm)[:, :, 2]
    assert np.allclose(np.sum(n_at * ray[:500], axis=1), COS_MAX_TILT, atol=1e-12)
    assert np.all(t[:, 2] >= 400.0) and np.all(t[:, 2] <= 1600.0)


def test_ambiguity_test_on_noise_free_and_noisy_data():
    rng = np.random.default_rng(6)
    s = generate(rng, 200, f=800.0, w=200.0, n=10, sigma_i=0.0, sigma_m=0.0, corners=False, mode=2)
    d, sse_p, sse_a = ambiguity_d(s.r, s.t, s.model, s.image, 800.0, 200.0, 0.0)
    assert np.all(sse_p < 1e-12) and np.all(sse_a > 1e-9) and np.all(np.isposinf(d))
    s = generate(rng, 2000, f=800.0, w=200.0, n=10, sigma_i=2.0, sigma_m=0.0, corners=False, mode=2)
    _, sse_p, _ = ambiguity_d(s.r, s.t, s.model, s.image, 800.0, 200.0, 2.0)
    # The ML homography's residual has 2n - 8 degrees of freedom: E[SSE_p] = (2n - 8) sigma^2.
    assert abs(np.mean(sse_p) / (12 * 4.0) - 1) < 0.05
    kept = generate(rng, 300, f=800.0, w=200.0, n=10, sigma_i=2.0, sigma_m=0.0, corners=False, mode=1)
    d, _, _ = ambiguity_d(kept.r, kept.t, kept.model, kept.image, 800.0, 200.0, 2.0)
    assert len(kept) == 300 and np.all(d >= 5.0) and kept.rejected_ambiguous > 0


def test_corner_layout_and_visibility():
    rng = np.random.default_rng(8)
    s = generate(rng, 50, f=800.0, w=100.0, n=7, sigma_i=0.0, sigma_m=0.0, corners=True, mode=2)
    corners = 50.0 * np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]])
    assert np.array_equal(s.model[:, :4], np.broadcast_to(corners, (50, 4, 2)))
    assert np.all((s.image[..., 0] >= 0) & (s.image[..., 0] < 640) & (s.image[..., 1] >= 0) & (s.image[..., 1] < 480))


def test_register_adds_the_reproduce_subcommand():
    parser = argparse.ArgumentParser(prog="planarpose")
    sub = parser.add_subparsers(dest="command")
    cli.register(sub)
    args = parser.parse_args(
        ["reproduce", "--quick", "--only", "E6", "E7", "--seed", "3", "--jobs", "2", "--no-timing"]
    )
    assert args.func is cli.run and args.quick and args.only == ["E6", "E7"] and args.seed == 3
    assert args.out == "reproduction_out" and args.no_timing and args.trials is None
    assert "reproduce" in sub.choices and "IJCV 2014" in sub.choices["reproduce"].description


def test_unknown_experiment_is_an_error(tmp_path, capsys):
    assert cli.main(["--out", str(tmp_path), "--only", "E30", "--no-timing", "--no-progress"]) == 2
    assert "E30" in capsys.readouterr().err


def test_ippe_ho_beats_hdzh_dlt_on_e1_at_sigma_3():
    """Section 4.4 / Figure 1: on E1 at sigma_I = 3, IPPE+HO's mean rotation error is lower than
    HDZh+DLT's; 400 seeded Mode 1 trials, the paired difference at least 3 standard errors."""
    probed = mth.probe([IPPE_HO, HDZH_DLT])
    missing = [k for k, v in probed.items() if v]
    if missing:
        pytest.skip(f"not available in this build: {[probed[k] for k in missing]}")
    e1 = EXPERIMENTS["E1"]
    p = e1.params_at(3)
    s = generate(
        np.random.default_rng(2014),
        400,
        f=p["f"],
        w=p["w"],
        n=p["n"],
        sigma_i=p["sigma_i"],
        sigma_m=p["sigma_m"],
        corners=False,
        mode=1,
    )
    rot, _, _ = mth.evaluate_samples([IPPE_HO, HDZH_DLT], s, p["f"], 1, np.arange(400))
    assert np.all(np.isfinite(rot))
    diff = rot[1] - rot[0]
    se = np.std(diff, ddof=1) / math.sqrt(len(diff))
    assert rot[0].mean() < rot[1].mean()
    assert diff.mean() > 3 * se


def test_harness_geomref_reaches_planarpose_geomref_minimum():
    """The paper's GEOMREF (refine.py) given planarpose geomref's own pool (IPPE+HO, HDZh+DLT,
    HDSt+DLT) and the ML cost must land on the same minimum as planarpose's refinement."""
    import planarpose
    from planarpose.experiments.metrics import rotation_error_deg
    from planarpose.experiments.refine import geomref
    from planarpose.experiments.simulation import camera_matrix

    probed = mth.probe([IPPE_HO, HDZH_DLT])
    if any(probed.values()) or "geomref" not in mth.available_methods():
        pytest.skip("ippe / hd_zhang / geomref not available in this build")
    k = camera_matrix(800.0)
    s = generate(np.random.default_rng(31), 60, f=800.0, w=300.0, n=12, sigma_i=2.0, sigma_m=0.0, corners=False, mode=1)
    gaps = []
    for j in range(len(s)):
        m, x = s.model[j], s.image[j]
        ippe = planarpose.estimate("ippe", m, x, camera_matrix=k, homography="ho")
        pool = (
            ippe
            + planarpose.estimate("hd_zhang", m, x, camera_matrix=k, homography="dlt")
            + planarpose.estimate("hd_sturm", m, x, camera_matrix=k, homography="dlt")
        )
        ours = geomref(pool, ippe, m, x, k, 0.0, 1)[0]
        lib = planarpose.estimate("geomref", m, x, camera_matrix=k, homography="ho")[0]
        gaps.append(rotation_error_deg(ours.R, lib.R))
        assert ours.rms <= lib.rms * (1 + 1e-6) + 1e-9
    assert max(gaps) < 1e-4


def test_harness_geomref_is_exact_and_symmetric_cost_vanishes_on_clean_data():
    from planarpose.experiments.refine import cost, refine
    from planarpose.experiments.simulation import camera_matrix, rodrigues

    k = camera_matrix(800.0)
    s = generate(np.random.default_rng(32), 20, f=800.0, w=100.0, n=6, sigma_i=0.0, sigma_m=0.0, corners=True, mode=2)
    kick = rodrigues(np.tile([0.0, 0.6, 0.8], (20, 1)), np.full(20, np.radians(3.0)))
    for j in range(len(s)):
        for sym in (False, True):
            assert cost(s.r[j][None], s.t[j][None], s.model[j], s.image[j], k, sym)[0] < 1e-16
            r, t, _c = refine(kick[j] @ s.r[j], s.t[j] * 1.02, s.model[j], s.image[j], k, sym)
            assert np.degrees(np.arccos(np.clip((np.trace(r.T @ s.r[j]) - 1) / 2, -1, 1))) < 1e-5
            assert np.linalg.norm(t - s.t[j]) < 1e-6 * np.linalg.norm(s.t[j])
