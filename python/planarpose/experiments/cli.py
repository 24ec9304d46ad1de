"""``planarpose reproduce``: rerun the simulations of section 4 and the timing study of section
5.3.1 of Collins & Bartoli (IJCV 2014) and write a report to hold against the paper."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

DEFAULT_TRIALS = 5000
QUICK_TRIALS = 40
QUICK_TIMING_CONFIGS = 8
DEFAULT_TIMING_CONFIGS = 500

DESCRIPTION = """\
Rerun the simulation experiments E1-E29 of section 4 (Tables 2-10, Figures 1-6) and the timing
study of section 5.3.1 (Table 12, Figure 14; in Rust when cargo and the source tree are here,
and from Python) of Collins & Bartoli, "Infinitesimal Plane-based Pose Estimation" (IJCV 2014),
and write into --out: results.csv and results.json (every
statistic), one PNG per experiment plus composites laid out like the paper's figures,
report.md and report.html (figures and tables inline, a claims section stating each claim of
the paper, its test and whether this run confirms it) and CLAIMS_TABLE.md.

Runs in parallel over --jobs worker processes; results are deterministic in --seed and do not
depend on --jobs. Results are cached in OUT/cache, so an interrupted or repeated run computes
only what is missing.
"""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="reproduction_out", metavar="DIR", help="output directory (default: %(default)s)")
    p.add_argument(
        "--trials",
        type=int,
        default=None,
        metavar="N",
        help=f"poses per swept value (default {DEFAULT_TRIALS}, the paper's; {QUICK_TRIALS} with --quick)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"every experiment at {QUICK_TRIALS} trials per value and a short timing study (minutes)",
    )
    p.add_argument("--only", nargs="+", metavar="E", help="run only these experiments, e.g. --only E6 E7")
    p.add_argument("--seed", type=int, default=0, help="master seed (default: %(default)s)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all CPUs)")
    p.add_argument("--no-timing", action="store_true", help="skip the timing study (Table 12, Figure 14)")
    p.add_argument(
        "--timing-configs",
        type=int,
        default=None,
        metavar="K",
        help=f"configurations per n in the timing study (default {DEFAULT_TIMING_CONFIGS}; "
        f"{QUICK_TIMING_CONFIGS} with --quick)",
    )
    p.add_argument("--retime", action="store_true", help="measure the timing study again even if cached")
    p.add_argument(
        "--note", default=None, help="a sentence added to the report's header (e.g. why trials were reduced)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def register(subparsers) -> argparse.ArgumentParser:
    """Adds the ``reproduce`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "reproduce",
        help="rerun the paper's simulations and timing study, write a report",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(p)
    p.set_defaults(func=reproduce)
    return p


def _versions():
    out = {"python": platform.python_version()}
    for mod in ("numpy", "cv2", "poselib", "matplotlib", "planarpose"):
        try:
            m = __import__(mod)
            out[mod] = getattr(m, "__version__", "installed")
        except Exception:
            out[mod] = None
    return out


def reproduce(args) -> int:
    """The ``reproduce`` subcommand: simulations, timing, claims, report."""
    from . import claims as claims_mod
    from . import departures
    from .experiments import EXPERIMENTS
    from .report import write_all
    from .runner import Runner, _hash, write_atomically

    names = args.only or list(EXPERIMENTS)
    bad = [n for n in names if n not in EXPERIMENTS]
    if bad:
        print(f"unknown experiment(s) {bad}; expected names among E1..E29", file=sys.stderr)
        return 2
    names = [n for n in EXPERIMENTS if n in names]
    trials = args.trials if args.trials is not None else (QUICK_TRIALS if args.quick else DEFAULT_TRIALS)
    if trials < 1:
        print("--trials must be at least 1", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    progress = not args.no_progress
    t0 = time.perf_counter()
    results = {}
    with Runner(out, seed=args.seed, jobs=args.jobs, progress=progress) as runner:
        unavailable = {lab: why for lab, why in runner.probed.items() if why}
        for lab, why in unavailable.items():
            print(f"warning: {lab}: {why}", file=sys.stderr)
        for name in names:
            results[name] = runner.run(EXPERIMENTS[name], trials)
        sim_seconds = time.perf_counter() - t0
        computed = runner.computed_chunks
        probed, version, jobs = runner.probed, runner.version, runner.jobs
    timing = None
    t1 = time.perf_counter()
    if not args.no_timing:
        from .timing import run_timing

        configs = args.timing_configs or (QUICK_TIMING_CONFIGS if args.quick else DEFAULT_TIMING_CONFIGS)
        key = _hash(
            {
                "configs": configs,
                "seed": args.seed,
                "version": version,
                "probed": sorted(k for k, v in probed.items() if v is None),
            }
        )
        cache = out / "cache" / "timing.json"
        if cache.exists() and not args.retime:
            try:
                c = json.loads(cache.read_text())
                if c.get("key") == key:
                    timing = c["timing"]
            except (OSError, ValueError):
                timing = None
        if timing is None:
            timing = run_timing(
                probed,
                configs=configs,
                seed=args.seed,
                progress=progress,
                min_seconds=1e-4 if args.quick else 2e-4,
                budget_per_cell=0.5 if args.quick else 3.0,
            )
            text = json.dumps({"key": key, "timing": timing}).encode()
            write_atomically(cache, lambda fh: fh.write(text))
            computed += 1
    timing_seconds = time.perf_counter() - t1
    claims = claims_mod.evaluate(results, timing)
    cross = cross_check_opencv(args.seed)
    side_trials = 200 if args.quick else 2000
    departure_effects = {
        "variants": departures.variant_effects(results),
        "geomref": departures.geomref_effect(results),
        "psi": departures.psi_reading(args.seed, kept=side_trials),
        "p3p_random": departures.p3p_random_area_filter(args.seed, trials=side_trials),
    }
    trials_text = f"{trials} trials per swept value" + (
        "" if trials == DEFAULT_TRIALS else f" (the paper uses {DEFAULT_TRIALS})"
    )
    note = args.note or ""
    if trials < DEFAULT_TRIALS and not args.note:
        note = f"This run used {trials} trials per swept value instead of the paper's {DEFAULT_TRIALS}" + (
            " (--quick)." if args.quick else "."
        )
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    run_info = {
        "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "argv": sys.argv[1:],
        "trials": trials,
        "trials_text": trials_text,
        "trials_note": note,
        "quick": bool(args.quick),
        "seed": args.seed,
        "jobs": jobs,
        "experiments": names,
        "code_version": version,
        "planarpose_version": _versions().get("planarpose"),
        "versions": _versions(),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}, "
        f"load average {load[0]:.2f}",
        "simulation_seconds": sim_seconds,
        "timing_seconds": timing_seconds,
        "computed_chunks": computed,
        "unavailable": unavailable,
        "from_cache": {n: bool(r.get("from_cache")) for n, r in results.items()},
        "cross_checks": cross,
        "departures": departure_effects,
    }
    write_all(out, run_info, results, timing, claims)
    counts = {}
    for c in claims:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    print(
        f"wrote {out / 'report.md'} ({sim_seconds:.0f} s simulation, {timing_seconds:.0f} s timing); claims: "
        + ", ".join(f"{v} {k}" for k, v in counts.items()),
        file=sys.stderr,
    )
    return 0


def cross_check_opencv(seed: int, trials: int = 200) -> dict:
    """planarpose's IPPE+HO against OpenCV's SOLVEPNP_IPPE on the same E7-like samples (n = 20,
    w = 300, sigma_I = 3, Mode 1): the largest angle between their best rotations, and both mean
    rotation errors. A check that the IPPE being compared is the published algorithm."""
    try:
        import cv2
        import numpy as np

        from .experiments import IPPE_HO
        from .methods import MethodFailed, estimate_candidates
        from .metrics import rotation_error_deg
        from .simulation import camera_matrix, generate
    except ImportError as e:
        return {"skipped": str(e)}
    k = camera_matrix(800.0)
    s = generate(
        np.random.default_rng(np.random.SeedSequence([seed, 99])),
        trials,
        f=800.0,
        w=300.0,
        n=20,
        sigma_i=3.0,
        sigma_m=0.0,
        corners=False,
        mode=1,
    )
    diffs, e_pp, e_cv = [], [], []
    for j in range(trials):
        try:
            c = estimate_candidates(IPPE_HO, s.model[j], s.image[j], k, 0)[0]
        except MethodFailed:
            continue
        obj = np.column_stack([s.model[j], np.zeros(20)])
        _, rv, _, err = cv2.solvePnPGeneric(obj, s.image[j], k, None, flags=cv2.SOLVEPNP_IPPE)
        r_cv = cv2.Rodrigues(rv[int(np.argmin(np.ravel(err)))])[0]
        diffs.append(rotation_error_deg(c.R, r_cv))
        e_pp.append(rotation_error_deg(c.R, s.r[j]))
        e_cv.append(rotation_error_deg(r_cv, s.r[j]))
    return {
        "what": "IPPE+HO vs OpenCV SOLVEPNP_IPPE, n = 20, w = 300, sigma_I = 3, Mode 1",
        "trials": len(diffs),
        "max_angle_between_deg": float(max(diffs)) if diffs else None,
        "median_angle_between_deg": float(np.median(diffs)) if diffs else None,
        "mean_rot_error_planarpose_deg": float(np.mean(e_pp)) if e_pp else None,
        "mean_rot_error_opencv_deg": float(np.mean(e_cv)) if e_cv else None,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="planarpose reproduce", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_arguments(p)
    return reproduce(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
