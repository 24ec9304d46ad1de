"""Tests of `planarpose reproduce` (python/planarpose/experiments): outputs, determinism,
caching, the simulation's geometry, and one of the paper's claims on seeded data."""

from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np
import pytest

import planarpose
from planarpose.experiments import claims, cli, runner
from planarpose.experiments import methods as mth
from planarpose.experiments.experiments import EXPERIMENTS, HDZH_DLT, IPPE_HO, VARIANTS
from planarpose.experiments.report import CSV_COLUMNS, TIMING_COLUMNS
from planarpose.experiments.simulation import (
    COS_MAX_TILT,
    ambiguity_d,
    camera_matrix,
    generate,
    psi_max,
    sample_poses,
)
from planarpose.experiments.timing import rust_timing_unavailable

TINY = ["--trials", "3", "--seed", "11", "--timing-configs", "2", "--no-progress"]
STATUSES = set(claims.STATUSES)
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
    timing = doc["timing"]
    assert timing["grid"] == [4, 6, 10, 60, 160, 340, 500, 700]
    assert "IPPE+HO" in timing["python"]["median_ms"]
    assert {"OpenCV IPPE", "OpenCV EPnP", "OpenCV SQPnP"} <= set(timing["python"]["methods"])
    with open(run_dir / "timing.csv", newline="") as fh:
        assert next(csv.reader(fh)) == TIMING_COLUMNS
    md = (run_dir / "report.md").read_text()
    why = rust_timing_unavailable()
    if why is None:
        # Table 12 timed in Rust: every Table 12 column and both variants, labelled as ours.
        rust = timing["rust"]["median_ms"]
        assert {"IPPE+HO", "HDZh+DLT", "RPP-SP", "EPnP", "RPnP", "RPP-SP converged", "EPnP+GN"} <= set(rust)
        assert {"HO (homography)", "DLT (homography)"} <= set(rust)
        assert all(len(rust[m]) == 8 for m in ("IPPE+HO", "RPP-SP", "EPnP"))
        assert "| IPPE+HO (this project) |" in md and "Rust core" in doc["timing_ratios"]["source"]
    else:
        assert timing["rust"]["unavailable_reason"] == why and why in md
    found = doc["claims"]
    assert len(found) == len(claims.REGISTRY) >= 37
    for c in found:
        assert c["status"] in STATUSES and c["claim"] and c["test"] and c["evidence"]
        if "variant" in c:
            assert c["variant"]["status"] in STATUSES and set(c["variant"]["labels"]) <= set(VARIANTS)
    by_id = {c["id"]: c for c in found}
    assert "variant" in by_id["C8"] and "variant" not in by_id["C16"]
    html = (run_dir / "report.html").read_text()
    assert "## Claims" in md and 'id="claims"' in html
    assert "## Departures from the paper" in md and "](real/report.md)" in md and 'href="real/report.html"' in html
    for name in EXPERIMENTS:
        assert f"## {name}\n" in md and f'id="{name.lower()}"' in html
        assert f"]({name}.png)" in md and f'src="{name}.png"' in html
    for c in found:
        assert f"| {c['id']} |" in md
    assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>")
    table = (run_dir / "CLAIMS_TABLE.md").read_text()
    assert all(f"| {c['id']} |" in table for c in found)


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
    n_at = planarpose.rodrigues(axis * pm[:, None])[:, :, 2]
    assert np.allclose(np.sum(n_at * ray[:500], axis=1), COS_MAX_TILT, atol=1e-12)
    assert np.all(t[:, 2] >= 400.0) and np.all(t[:, 2] <= 1600.0)


def test_ambiguity_test_on_noise_free_and_noisy_data():
    rng = np.random.default_rng(6)
    s = generate(rng, 200, f=800.0, w=200.0, n=10, sigma_i=0.0, sigma_m=0.0, corners=False, mode=2)
    d, sse_p, sse_a = ambiguity_d(s.model, s.image, 800.0, 200.0, 0.0)
    assert np.all(sse_p < 1e-12) and np.all(sse_a > 1e-9) and np.all(np.isposinf(d))
    s = generate(rng, 2000, f=800.0, w=200.0, n=10, sigma_i=2.0, sigma_m=0.0, corners=False, mode=2)
    _, sse_p, _ = ambiguity_d(s.model, s.image, 800.0, 200.0, 2.0)
    # The ML homography's residual has 2n - 8 degrees of freedom: E[SSE_p] = (2n - 8) sigma^2.
    assert abs(np.mean(sse_p) / (12 * 4.0) - 1) < 0.05
    kept = generate(rng, 300, f=800.0, w=200.0, n=10, sigma_i=2.0, sigma_m=0.0, corners=False, mode=1)
    d, _, _ = ambiguity_d(kept.model, kept.image, 800.0, 200.0, 2.0)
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
    assert args.func is cli.reproduce and args.quick and args.only == ["E6", "E7"] and args.seed == 3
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
    rot, _, nsol, _ = mth.evaluate_samples([IPPE_HO, HDZH_DLT], s, camera_matrix(p["f"]), 1, np.arange(400))
    assert np.all(nsol[0] == 2) and np.all(nsol[1] == 1)
    assert np.all(np.isfinite(rot))
    diff = rot[1] - rot[0]
    se = np.std(diff, ddof=1) / math.sqrt(len(diff))
    assert rot[0].mean() < rot[1].mean()
    assert diff.mean() > 3 * se


def test_harness_geomref_reaches_planarpose_geomref_minimum():
    """The paper's GEOMREF (refine.py) given planarpose geomref's own pool (IPPE+HO, HDZh+DLT,
    HDSt+DLT) and the ML cost must land on the same minimum as planarpose's refinement."""
    from planarpose.experiments.metrics import rotation_error_deg
    from planarpose.experiments.refine import geomref

    probed = mth.probe([IPPE_HO, HDZH_DLT])
    if any(probed.values()) or "geomref" not in mth.method_names():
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
        ours = geomref(pool, ippe, m, x, k, False, 1)[0]
        lib = planarpose.estimate("geomref", m, x, camera_matrix=k, homography="ho")[0]
        gaps.append(rotation_error_deg(ours.R, lib.R))
        assert ours.rms <= lib.rms * (1 + 1e-6) + 1e-9
    assert max(gaps) < 1e-4


def test_harness_geomref_is_exact_and_symmetric_cost_vanishes_on_clean_data():
    from types import SimpleNamespace

    from planarpose.experiments.metrics import rotation_error_deg
    from planarpose.experiments.refine import refine, start_cost

    k = camera_matrix(800.0)
    s = generate(np.random.default_rng(32), 20, f=800.0, w=100.0, n=6, sigma_i=0.0, sigma_m=0.0, corners=True, mode=2)
    kick = planarpose.rodrigues(np.tile([0.0, 0.6, 0.8], (20, 1)) * np.radians(3.0))
    for j in range(len(s)):
        for sym in (False, True):
            truth = SimpleNamespace(R=s.r[j], t=s.t[j])
            assert start_cost(truth, s.model[j], s.image[j], k, sym) < 1e-16
            kicked = SimpleNamespace(R=kick[j] @ s.r[j], t=s.t[j] * 1.02)
            assert start_cost(kicked, s.model[j], s.image[j], k, sym) > 1.0
            got = refine(kicked, s.model[j], s.image[j], k, sym)
            assert rotation_error_deg(got.R, s.r[j]) < 1e-5
            assert np.linalg.norm(got.t - s.t[j]) < 1e-6 * np.linalg.norm(s.t[j])


# --- the cache survives a run killed at any moment (issue 8, item 12) -----------------------------


def test_a_chunk_left_unreadable_is_recomputed_and_the_run_resumes(tmp_path):
    """A chunk file truncated by a killed run (as before writes were atomic) or corrupted is
    treated as missing: the rerun recomputes that chunk only and gets the same statistics."""
    args = ["--out", str(tmp_path), "--jobs", "1", "--only", "E12", "--no-timing", *TINY]
    assert cli.main(args) == 0
    before = _stats(_load(tmp_path))["E12"]
    chunks = sorted((tmp_path / "cache" / "chunks" / "E12").glob("*.npz"))
    assert len(chunks) == len(EXPERIMENTS["E12"].values)
    chunks[0].write_bytes(chunks[0].read_bytes()[:100])  # truncated mid-write
    chunks[1].write_bytes(b"not a chunk")  # corrupted
    (tmp_path / "cache" / "E12.json").write_text('{"key": "trunc')  # the final entry cut short
    assert cli.main(args) == 0
    doc = _load(tmp_path)
    assert doc["run"]["computed_chunks"] == 2
    assert _stats(doc)["E12"] == before
    assert not list((tmp_path / "cache").rglob("*.tmp"))


def test_a_chunk_write_interrupted_midway_leaves_no_partial_file(tmp_path):
    """save_chunk writes a temporary file and renames it: an interruption during the write
    leaves neither the chunk path nor the temporary file behind."""
    path = tmp_path / "chunk.npz"
    arr = np.zeros((2, 3))

    def interrupted(fh, **_):
        fh.write(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt

    saved = runner.np.savez
    runner.np.savez = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            runner.save_chunk(path, arr, arr, arr.astype(int), np.zeros(4), [[]])
    finally:
        runner.np.savez = saved
    assert not path.exists() and not list(tmp_path.iterdir())
    runner.save_chunk(path, arr, arr + 1, arr.astype(int), np.arange(4), [["m"]])
    _rot, tra, _nsol, sampling, msgs = runner.load_chunk(path)
    assert np.array_equal(tra, arr + 1) and np.array_equal(sampling, np.arange(4)) and msgs == [["m"]]
    path.write_bytes(path.read_bytes()[:-10])
    assert runner.load_chunk(path) is None and runner.load_chunk(tmp_path / "missing.npz") is None


# --- claim tests on synthetic statistics ---------------------------------------------------------


def _fake(values, stats, sweep="n", params=None):
    """A minimal experiment aggregate: stats maps label -> list (per value) of
    (rot mean, rot median, trans mean, trans median)."""
    per_value = []
    for vi, v in enumerate(values):
        per_value.append(
            {
                "value": v,
                "stats": {
                    lab: {
                        "rot": {"mean": x[vi][0], "median": x[vi][1]},
                        "trans": {"mean": x[vi][2], "median": x[vi][3]},
                    }
                    for lab, x in stats.items()
                },
                "paired": {},
            }
        )
    pooled = {
        lab: {
            "rot": {"mean": float(np.mean([r[0] for r in x])), "median": 0.0},
            "trans": {"mean": float(np.mean([r[2] for r in x])), "median": 0.0},
        }
        for lab, x in stats.items()
    }
    return {
        "methods": list(stats),
        "values": list(values),
        "sweep": sweep,
        "per_value": per_value,
        "pooled": pooled,
        "pooled_paired": {},
        "params": params or {"sigma_m": 0.0},
    }


def _claim(results, cid, timing=None):
    return next(c for c in claims.evaluate(results, timing) if c["id"] == cid)


def test_significantly_means_the_reports_1_5x_threshold():
    """C18: RPnP 1.4x IPPE+HO's error everywhere is lower, but not 'significantly' lower."""
    values = list(range(4, 11))
    rows = {"IPPE+HO": [(1.0, 1.0, 1.0, 1.0)] * 7, "RPnP": [(1.4, 1.4, 1.4, 1.4)] * 7}
    res = {f"E{k}": _fake(values, rows) for k in range(18, 24)}
    c = _claim(res, "C18")
    assert c["status"] == "not confirmed" and "0 of 84" in c["evidence"] and "merely lower: 84 of 84" in c["evidence"]
    rows["RPnP"] = [(1.6, 1.6, 1.6, 1.6)] * 7
    res = {f"E{k}": _fake(values, rows) for k in range(18, 24)}
    assert _claim(res, "C18")["status"] == "confirmed"


def test_the_gap_claim_is_judged_on_the_absolute_gap_and_reports_the_ratio():
    """C17: the ratio RPnP/GEOMREF falls from E15 to E17 while the absolute gap grows."""
    values = list(range(4, 11))
    res = {}
    for e, (rpnp, geo) in zip(("E15", "E16", "E17"), ((2.0, 1.0), (3.5, 2.0), (6.0, 4.0))):
        res[e] = _fake(values, {"RPnP": [(rpnp, 0, 0, 0)] * 7, "GEOMREF": [(geo, 0, 0, 0)] * 7})
    c = _claim(res, "C17")
    assert c["status"] == "confirmed" and "(increasing); ratio: 2.000, 1.750, 1.500 (falling)" in c["evidence"]


def test_an_unmeasurable_ranking_is_said_so():
    """C5: when IPPE's five homography estimators differ by < 1 %, the claim is 'no measurable
    difference', not 'not confirmed'."""
    from planarpose.experiments.experiments import HE_LABEL, HE_METHODS

    values = [0, 1]
    res = {}
    for e in ("E1", "E2", "E3", "E4", "E5"):
        rows = {}
        for pm in ("IPPE", "HDZh", "HDSt"):
            for h in HE_METHODS:
                base = 1.0 if pm == "IPPE" else 3.0
                # IPPE: DLT lowest, HO 0.5 % above it.
                x = base * (1.0 + {"dlt": 0.0, "taubin": 0.004, "ho": 0.005, "mlgn": 0.003, "stgn": 0.003}[h])
                rows[f"{pm}+{HE_LABEL[h]}"] = [(x, x, x, x)] * 2
        res[e] = _fake(values, rows, sweep="sigma_i")
    c = _claim(res, "C5")
    assert c["status"] == "no measurable difference" and "no measurable ranking" in c["evidence"]
    assert _claim(res, "C6")["status"] == "confirmed"


def test_closeness_to_geomref_is_tested_on_medians_as_well_as_means():
    """C10: means within 10 % of GEOMREF but medians 20 % above it: partly confirmed."""
    values = [8, 10, 15, 20, 25, 30, 40, 50]
    rows = {"IPPE+HO": [(1.05, 1.2, 1.05, 1.2)] * 8, "GEOMREF": [(1.0, 1.0, 1.0, 1.0)] * 8}
    res = {f"E{k}": _fake(values, rows) for k in range(6, 12)}
    c = _claim(res, "C10")
    assert c["status"] == "partly confirmed"
    assert c["evidence"].startswith("means: 60 of 60 hold") and "medians: 0 of 60 hold" in c["evidence"]


def test_claims_naming_a_baseline_are_rerun_with_this_projects_variant():
    """C8 on the toolbox's RPP-SP (worse than IPPE+HO) and on RPP-SP converged (better)."""
    values = [8, 10, 15, 20, 25, 30, 40, 50]
    rows = {
        "IPPE+HO": [(1.0, 1.0, 1.0, 1.0)] * 8,
        "RPP-SP": [(1.3, 1.0, 1.0, 1.0)] * 8,
        "RPP-SP converged": [(0.95, 0.9, 1.0, 1.0)] * 8,
    }
    res = {f"E{k}": _fake(values, rows) for k in range(6, 12)}
    c = _claim(res, "C8")
    assert c["status"] == "confirmed"
    assert c["variant"]["status"] == "not confirmed" and c["variant"]["labels"] == {"RPP-SP": "RPP-SP converged"}
