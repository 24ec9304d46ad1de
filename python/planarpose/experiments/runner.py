"""Running the experiments: chunks of trials in worker processes, deterministic seeding, caching.

Work is split into chunks of at most CHUNK trials per swept value. The samples and method seeds
of a chunk come from ``numpy.random.SeedSequence([seed, experiment number, value index, chunk
index])``, so the statistics do not depend on the number of workers or on the order in which
chunks finish. Each finished chunk is written to OUT/cache/chunks/<experiment>/<hash>.npz at
once, atomically (a temporary file in the same folder, then a rename), and a chunk file that
cannot be read is treated as missing and recomputed, so a run killed at any moment — even
mid-write — resumes where it stopped. Each finished experiment is written (atomically too) to
OUT/cache/<experiment>.json under a key hashing its parameters, the trial count, the seed, the
available methods and the code version (the numeric experiment modules' source, planarpose's
version and its compiled extension).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from . import methods as mth
from .experiments import EXPERIMENTS
from .metrics import summarize
from .simulation import camera_matrix, generate

CHUNK = 250
#: The process's umask, read once (os.umask can only be read by setting it).
_UMASK = os.umask(0)
os.umask(_UMASK)
_HERE = Path(__file__).resolve().parent
#: Modules whose source decides the numbers (report/plot code does not invalidate the cache).
_NUMERIC_MODULES = ("experiments.py", "simulation.py", "metrics.py", "methods.py", "runner.py", "refine.py")


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:20]


def code_version() -> str:
    h = hashlib.sha256()
    for name in _NUMERIC_MODULES:
        h.update((_HERE / name).read_bytes())
    try:
        import planarpose

        h.update(str(getattr(planarpose, "__version__", "")).encode())
        roots = [Path(p) for p in getattr(planarpose, "__path__", [])]
    except Exception:
        roots = []
    for root in roots:  # the compiled extension: the methods' numerics
        for p in sorted(root.glob("*")):
            if p.suffix in (".so", ".pyd") and p.is_file():
                h.update(p.name.encode())
                h.update(p.read_bytes())
    return h.hexdigest()[:16]


def write_atomically(path: Path, write) -> None:
    """``write(file object)`` into a temporary file next to ``path``, then rename it over
    ``path``: readers see either the old file or the whole new one, never a partial one."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp's 0600 would make the cache private
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_chunk(path: Path, rot, tra, nsol, sampling, msgs) -> None:
    write_atomically(
        path,
        lambda fh: np.savez(fh, rot=rot, tra=tra, nsol=nsol, sampling=sampling, msgs=np.array(json.dumps(msgs))),
    )


def load_chunk(path: Path):
    """(rot, tra, nsol, sampling, msgs) of a chunk file, or None when it is missing or cannot be
    read whole (e.g. left truncated by a run killed before atomic writes existed)."""
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["rot"], z["tra"], z["nsol"], z["sampling"], json.loads(str(z["msgs"]))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def experiment_specs(exp, probed: dict):
    """(runnable specs, unavailable specs) of an experiment in this build (see methods.probe)."""
    run = [s for s in exp.methods if probed.get(s.label) is None]
    missing = [s for s in exp.methods if probed.get(s.label) is not None]
    return run, missing


def chunk_plan(trials: int):
    """[(chunk index, count)] covering `trials`."""
    out, ci, left = [], 0, trials
    while left > 0:
        out.append((ci, min(CHUNK, left)))
        left -= CHUNK
        ci += 1
    return out


def run_chunk(task):
    """Worker: simulate and evaluate one chunk. Returns plain arrays (picklable)."""
    name, vi, ci, count, seed, labels = task
    exp = EXPERIMENTS[name]
    specs = [s for s in exp.methods if s.label in labels]
    p = exp.params_at(exp.values[vi])
    ss = np.random.SeedSequence([seed, exp.number, vi, ci])
    data_ss, method_ss = ss.spawn(2)
    rng = np.random.default_rng(data_ss)
    samples = generate(
        rng,
        count,
        f=p["f"],
        w=p["w"],
        n=p["n"],
        sigma_i=p["sigma_i"],
        sigma_m=p["sigma_m"],
        corners=exp.corners,
        mode=exp.mode,
    )
    seeds = np.random.default_rng(method_ss).integers(0, 2**63 - 1, size=count)
    rot, tra, nsol, msgs = mth.evaluate_samples(
        specs, samples, camera_matrix(p["f"]), exp.mode, seeds, symmetric=p["sigma_m"] > 0
    )
    sampling = np.array([samples.drawn, samples.rejected_geometry, samples.rejected_ambiguous, samples.accepted])
    return name, vi, ci, rot, tra, nsol, sampling, msgs


class Runner:
    def __init__(self, out_dir, seed=0, jobs=None, progress=True, log=None):
        self.out = Path(out_dir)
        self.cache = self.out / "cache"
        self.cache.mkdir(parents=True, exist_ok=True)
        self.seed = int(seed)
        self.jobs = max(1, int(jobs or os.cpu_count() or 1))
        self.progress = progress
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.version = code_version()
        self.probed = mth.probe([s for e in EXPERIMENTS.values() for s in e.methods])
        self._pool = None
        self.computed_chunks = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.terminate() if exc[0] else self._pool.close()
            self._pool.join()
            self._pool = None

    def _map(self, tasks):
        if self.jobs == 1 or len(tasks) == 1:
            for t in tasks:
                yield run_chunk(t)
            return
        if self._pool is None:
            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
            self._pool = ctx.Pool(self.jobs)
        yield from self._pool.imap_unordered(run_chunk, tasks)

    def key(self, exp, trials, labels):
        return _hash(
            {
                "exp": exp.describe(),
                "trials": trials,
                "seed": self.seed,
                "version": self.version,
                "labels": labels,
                "chunk": CHUNK,
            }
        )

    def run(self, exp, trials):
        specs, missing = experiment_specs(exp, self.probed)
        labels = [s.label for s in specs]
        key = self.key(exp, trials, labels)
        final = self.cache / f"{exp.name}.json"
        if final.exists():
            try:
                cached = json.loads(final.read_text())
                if cached.get("key") == key:
                    res = cached["result"]
                    res["from_cache"] = True
                    res["computed_chunks"] = 0
                    return res
            except (OSError, ValueError, UnicodeDecodeError):
                pass
        t0 = time.perf_counter()
        chunk_dir = self.cache / "chunks" / exp.name
        chunk_dir.mkdir(parents=True, exist_ok=True)
        base = {"exp": exp.describe(), "seed": self.seed, "version": self.version, "labels": labels, "chunk": CHUNK}
        results, tasks = {}, []
        for vi in range(len(exp.values)):
            for ci, count in chunk_plan(trials):
                path = chunk_dir / f"{_hash({**base, 'vi': vi, 'ci': ci, 'count': count})}.npz"
                chunk = load_chunk(path)
                if chunk is not None:
                    results[(vi, ci)] = chunk
                    continue
                tasks.append(((exp.name, vi, ci, count, self.seed, labels), path))
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(
                total=trials * len(exp.values),
                desc=exp.name,
                unit="trial",
                file=sys.stderr,
                leave=True,
                dynamic_ncols=True,
            )
            bar.update(sum(r[0].shape[1] for r in results.values()))
        paths = {t[1:3]: p for t, p in tasks}
        counts = {t[1:3]: t[3] for t, p in tasks}
        for _name, vi, ci, rot, tra, nsol, sampling, msgs in self._map([t for t, _ in tasks]):
            save_chunk(paths[(vi, ci)], rot, tra, nsol, sampling, msgs)
            results[(vi, ci)] = (rot, tra, nsol, sampling, msgs)
            self.computed_chunks += 1
            if bar is not None:
                bar.update(counts[(vi, ci)])
        if bar is not None:
            bar.close()
        res = aggregate(exp, trials, specs, missing, results, self.probed)
        res.update(
            key=key,
            seed=self.seed,
            code_version=self.version,
            seconds=time.perf_counter() - t0,
            computed_chunks=len(tasks),
        )
        text = json.dumps({"key": key, "result": res}, allow_nan=True).encode()
        write_atomically(final, lambda fh: fh.write(text))
        res["from_cache"] = False
        return res


def aggregate(exp, trials, specs, missing, results, probed):
    """Statistics per method per swept value, pooled over the sweep, and sampling rates."""
    nv = len(exp.values)
    per_value, pooled_rot, pooled_tra = [], [[] for _ in specs], [[] for _ in specs]
    msgs = {s.label: [] for s in specs}
    for vi in range(nv):
        cis = sorted(ci for (v, ci) in results if v == vi)
        rot = np.concatenate([results[(vi, ci)][0] for ci in cis], axis=1) if specs else np.zeros((0, trials))
        tra = np.concatenate([results[(vi, ci)][1] for ci in cis], axis=1) if specs else np.zeros((0, trials))
        nsol = np.concatenate([results[(vi, ci)][2] for ci in cis], axis=1) if specs else np.zeros((0, trials))
        samp = np.sum([results[(vi, ci)][3] for ci in cis], axis=0)
        for ci in cis:
            for i, s in enumerate(specs):
                for m in results[(vi, ci)][4][i]:
                    if len(msgs[s.label]) < 3 and m not in msgs[s.label]:
                        msgs[s.label].append(m)
        stats = {}
        for i, s in enumerate(specs):
            stats[s.label] = {
                "rot": summarize(rot[i]),
                "trans": summarize(tra[i]),
                # Trials by number of candidates returned (index k: k candidates; 0: failed).
                "solutions": np.bincount(nsol[i], minlength=mth.MAX_COUNTED_SOLUTIONS + 1).tolist(),
            }
            pooled_rot[i].append(rot[i])
            pooled_tra[i].append(tra[i])
        paired = paired_differences(specs, rot, tra)
        drawn, rej_geo, rej_amb, acc = (int(x) for x in samp)
        per_value.append(
            {
                "value": exp.values[vi],
                "params": exp.params_at(exp.values[vi]),
                "stats": stats,
                "paired": paired,
                "sampling": {
                    "drawn": drawn,
                    "rejected_geometry": rej_geo,
                    "rejected_ambiguous": rej_amb,
                    "accepted": acc,
                    "ambiguous_fraction_of_valid": (rej_amb / (drawn - rej_geo)) if drawn > rej_geo else 0.0,
                },
            }
        )
    pooled = {
        s.label: {"rot": summarize(np.concatenate(pooled_rot[i])), "trans": summarize(np.concatenate(pooled_tra[i]))}
        for i, s in enumerate(specs)
    }
    pooled_paired = paired_differences(
        specs,
        np.array([np.concatenate(x) for x in pooled_rot]).reshape(len(specs), -1),
        np.array([np.concatenate(x) for x in pooled_tra]).reshape(len(specs), -1),
    )
    return {
        "name": exp.name,
        "figure": exp.figure,
        "table": exp.table,
        "sweep": exp.sweep,
        "values": list(exp.values),
        "mode": exp.mode,
        "corners": exp.corners,
        "params": {k: getattr(exp, k) for k in ("f", "w", "n", "sigma_i", "sigma_m")},
        "trials": trials,
        "methods": [s.label for s in specs],
        "method_names": {s.label: s.method for s in specs},
        "method_options": {s.label: dict(s.options) for s in specs},
        "unavailable": [{"label": s.label, "method": s.method, "reason": probed.get(s.label)} for s in missing],
        "per_value": per_value,
        "pooled": pooled,
        "pooled_paired": pooled_paired,
        "failure_messages": {k: v for k, v in msgs.items() if v},
    }


def paired_differences(specs, rot, tra):
    """For every ordered pair "a|b" (a before b in the spec order): the mean over trials of
    error(a) - error(b) on the same samples, its standard error and the number of trials where
    both succeeded, for rotation and translation. Lets a claim say whether a difference is
    larger than sampling noise."""
    out = {}
    for i in range(len(specs)):
        for j in range(i + 1, len(specs)):
            entry = {}
            for key, arr in (("rot", rot), ("trans", tra)):
                d = arr[i] - arr[j]
                d = d[np.isfinite(d)]
                if d.size > 1:
                    entry[key] = [float(np.mean(d)), float(np.std(d, ddof=1) / np.sqrt(d.size)), int(d.size)]
                else:
                    entry[key] = [float(np.mean(d)) if d.size else float("nan"), float("nan"), int(d.size)]
            out[f"{specs[i].label}|{specs[j].label}"] = entry
    return out
