//! Time per call of pose methods in the Rust core (`methods::estimate`, normalised input, single
//! thread): the algorithms, without any binding's call overhead. Prints one JSON object per line.
//!
//! Two modes.
//! - Without arguments (`benchmarks/bench_methods.py`): every method with default options on
//!   its own seeded §4.1-like scenes at the n of the paper's Table 12 (plus n = 100); lines
//!   `{"method": …, "n": …, "seconds": …}`, the median over configurations.
//! - `--scenes FILE --spec 'LABEL|method|homography' … [--min-seconds S] [--seed K]`
//!   (`planarpose reproduce`, Table 12; method `homography` times a homography estimator
//!   alone): the given configurations — the file holds, per
//!   configuration, little-endian f64: n, then n model points (x, y), then n normalised image
//!   points (x, y) — and the given specs. Per configuration the specs run in a seeded shuffled
//!   order (so a shared machine's drift hits all alike), each call repeated until `S` seconds
//!   have passed. Lines `{"label": …, "n": …, "median_s": …, "q25_s": …, "q75_s": …,
//!   "configs": …, "failures": …}`, quantiles over configurations.
//!
//!     cargo run --release -p planarpose --example time_methods [-- --quick]

use nalgebra::Vector2;
use planarpose::homography::{self, HomographyMethod};
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::plane::ModelPoints;
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

/// A paper-style scene (§4.1, f = 800, w = 300): n points on a square, noisy normalised image.
fn scene(rng: &mut SplitMix64, n: usize) -> Scene {
    let f = 800.0;
    loop {
        let (ax, ay) = (rng.range(-0.4, 0.4), rng.range(-0.3, 0.3));
        let depth = rng.range(f / 2.0, 2.0 * f);
        let tilt = rng.range(0.0, 1.0);
        let spin = rng.range(0.0, std::f64::consts::TAU);
        let (st, ct) = tilt.sin_cos();
        let (ss, cs) = spin.sin_cos();
        let model: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-150.0, 150.0), rng.range(-150.0, 150.0)])
            .collect();
        let mut image = Vec::with_capacity(n);
        let mut ok = true;
        for p in &model {
            let (x, y) = (cs * p[0] - ss * p[1], ss * p[0] + cs * p[1]);
            let (y2, z2) = (ct * y, st * y);
            let (cx, cy, cz) = (x + ax * depth, y2 + ay * depth, z2 + depth);
            if cz <= 0.0 {
                ok = false;
            }
            image.push([cx / cz + rng.normal() / f, cy / cz + rng.normal() / f]);
        }
        if ok {
            return (model, image);
        }
    }
}

/// Seconds per call of `call`, repeated until `min_seconds` have passed (after one warm call).
fn seconds_per_call<T>(mut call: impl FnMut() -> T, min_seconds: f64) -> f64 {
    black_box(call());
    let mut reps = 0u64;
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < min_seconds {
        black_box(call());
        reps += 1;
    }
    start.elapsed().as_secs_f64() / reps as f64
}

fn every_method(quick: bool) {
    let configs = if quick { 5 } else { 21 };
    let min_seconds = if quick { 2e-3 } else { 1e-2 };
    // The paper's Table 12 grid, plus n = 100 for the README's solver table.
    let grid = [4usize, 6, 10, 60, 100, 160, 340, 500, 700];
    for &method in Method::ALL {
        let info = method.info();
        for &n in &grid {
            if n < info.min_points {
                continue;
            }
            let mut rng = SplitMix64::new(n as u64 * 7919);
            let mut times = Vec::with_capacity(configs);
            for c in 0..configs {
                let (model, image) = scene(&mut rng, n);
                let opts = MethodOptions::default().with_seed(c as u64);
                let call = || {
                    estimate(
                        method,
                        ModelPoints::Planar(&model),
                        Observations::Normalized(&image),
                        &opts,
                    )
                };
                if call().is_err() {
                    continue;
                }
                times.push(seconds_per_call(|| call().ok(), min_seconds));
            }
            if times.is_empty() {
                continue;
            }
            times.sort_by(f64::total_cmp);
            println!(
                "{{\"method\": \"{}\", \"n\": {}, \"seconds\": {:e}}}",
                info.name,
                n,
                times[times.len() / 2]
            );
        }
    }
}

/// What a spec times: a pose method through `methods::estimate`, or a homography estimator
/// alone (`homography::estimate` on the model and normalised image points).
enum Timed {
    Method(Method),
    Homography(HomographyMethod),
}

/// A timed spec: its label, what it times and the options.
struct Spec {
    label: String,
    timed: Timed,
    opts: MethodOptions,
}

/// `LABEL|method|homography` (homography may be empty: the method's default), or
/// `LABEL|homography|name` for a homography estimator alone.
fn parse_spec(s: &str) -> Result<Spec, String> {
    let parts: Vec<&str> = s.split('|').collect();
    let [label, method, homography] = parts[..] else {
        return Err(format!("--spec wants 'LABEL|method|homography', got {s:?}"));
    };
    let mut opts = MethodOptions::default();
    if !homography.is_empty() {
        opts.homography = HomographyMethod::from_name(homography).map_err(|e| e.to_string())?;
    }
    let timed = if method == "homography" {
        Timed::Homography(opts.homography)
    } else {
        Timed::Method(Method::from_name(method).map_err(|e| e.to_string())?)
    };
    Ok(Spec {
        label: label.to_string(),
        timed,
        opts,
    })
}

/// One configuration: model points and normalised image points.
type Scene = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// The configurations of a `--scenes` file.
fn read_scenes(path: &str) -> Result<Vec<Scene>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let (chunks, rest) = bytes.as_chunks::<8>();
    if !rest.is_empty() {
        return Err(format!("{path}: not a whole number of f64"));
    }
    let values: Vec<f64> = chunks.iter().map(|c| f64::from_le_bytes(*c)).collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < values.len() {
        let n = values[i];
        if !(n >= 1.0 && n.fract() == 0.0) {
            return Err(format!("{path}: bad point count {n} at value {i}"));
        }
        let n = n as usize;
        let end = i + 1 + 4 * n;
        if end > values.len() {
            return Err(format!("{path}: truncated configuration at value {i}"));
        }
        let pts = |start: usize| -> Vec<[f64; 2]> {
            (0..n)
                .map(|k| [values[start + 2 * k], values[start + 2 * k + 1]])
                .collect()
        };
        out.push((pts(i + 1), pts(i + 1 + 2 * n)));
        i = end;
    }
    Ok(out)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let x = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (x.floor() as usize, x.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (x - lo as f64)
}

fn timed_specs(
    scenes_path: &str,
    specs: &[Spec],
    min_seconds: f64,
    seed: u64,
) -> Result<(), String> {
    let scenes = read_scenes(scenes_path)?;
    let mut rng = SplitMix64::new(seed);
    // (spec index, n) → per-configuration seconds, and failures.
    let mut times: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let mut failures: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for (c, (model, image)) in scenes.iter().enumerate() {
        let n = model.len();
        let (u, q): (Vec<Vector2<f64>>, Vec<Vector2<f64>>) = model
            .iter()
            .zip(image)
            .map(|(m, i)| (Vector2::new(m[0], m[1]), Vector2::new(i[0], i[1])))
            .unzip();
        let mut order: Vec<usize> = (0..specs.len()).collect();
        for k in (1..order.len()).rev() {
            order.swap(k, rng.below(k + 1));
        }
        for &s in &order {
            let spec = &specs[s];
            let opts = spec.opts.with_seed(c as u64);
            let t = match spec.timed {
                Timed::Method(method) => {
                    let call = || {
                        estimate(
                            method,
                            ModelPoints::Planar(model),
                            Observations::Normalized(image),
                            &opts,
                        )
                    };
                    (n >= method.info().min_points && call().is_ok())
                        .then(|| seconds_per_call(|| call().ok(), min_seconds))
                }
                Timed::Homography(h) => {
                    let call = || homography::estimate(h, &u, &q);
                    call()
                        .is_ok()
                        .then(|| seconds_per_call(|| call().ok(), min_seconds))
                }
            };
            match t {
                Some(t) => times.entry((s, n)).or_default().push(t),
                None => *failures.entry((s, n)).or_default() += 1,
            }
        }
    }
    let mut keys: Vec<(usize, usize)> = times.keys().chain(failures.keys()).copied().collect();
    keys.sort_unstable();
    keys.dedup();
    for (s, n) in keys {
        let mut v = times.get(&(s, n)).cloned().unwrap_or_default();
        v.sort_by(f64::total_cmp);
        let fails = failures.get(&(s, n)).copied().unwrap_or(0);
        let stat = |q: f64| {
            if v.is_empty() {
                "null".to_string()
            } else {
                format!("{:e}", quantile(&v, q))
            }
        };
        println!(
            "{{\"label\": \"{}\", \"n\": {n}, \"median_s\": {}, \"q25_s\": {}, \"q75_s\": {}, \
             \"configs\": {}, \"failures\": {fails}}}",
            specs[s].label.replace('\\', "\\\\").replace('"', "\\\""),
            stat(0.5),
            stat(0.25),
            stat(0.75),
            v.len()
        );
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut scenes, mut specs, mut min_seconds, mut seed) = (None, Vec::new(), 2e-4, 0u64);
    let mut quick = false;
    let mut it = args.iter();
    let fail = |msg: String| -> ! {
        eprintln!("time_methods: {msg}");
        std::process::exit(2)
    };
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .unwrap_or_else(|| fail(format!("{a} needs a value")))
                .clone()
        };
        match a.as_str() {
            "--quick" => quick = true,
            "--scenes" => scenes = Some(value()),
            "--spec" => specs.push(parse_spec(&value()).unwrap_or_else(|e| fail(e))),
            "--min-seconds" => {
                min_seconds = value()
                    .parse()
                    .unwrap_or_else(|e| fail(format!("--min-seconds: {e}")))
            }
            "--seed" => {
                seed = value()
                    .parse()
                    .unwrap_or_else(|e| fail(format!("--seed: {e}")))
            }
            other => fail(format!("unknown argument {other:?}")),
        }
    }
    match scenes {
        None => every_method(quick),
        Some(path) => {
            if specs.is_empty() {
                fail("--scenes needs at least one --spec".to_string());
            }
            timed_specs(&path, &specs, min_seconds, seed).unwrap_or_else(|e| fail(e));
        }
    }
}
