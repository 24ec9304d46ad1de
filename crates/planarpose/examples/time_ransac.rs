//! Accuracy and time per call of `solve_ransac` (single thread) on seeded synthetic planar
//! scenes with outliers (`examples/support/scenes.rs`), for comparison with PoseLib's
//! `estimate_absolute_pose`, `cv2.solvePnPRansac` and `cv2.findHomography(USAC_MAGSAC)` + IPPE
//! (`benchmarks/bench_robust.py`).
//!
//! Two modes:
//!
//!     cargo run --release -p planarpose --example time_ransac [-- --trials 100]
//!
//! prints one JSON object per (n, outlier ratio): success rate (rotation error < 1°), median
//! rotation error (degrees) and translation error (fraction of the distance), median time per
//! call (seconds) and median hypotheses.
//!
//!     cargo run --release -p planarpose --example time_ransac -- --scenes FILE [--threshold 2]
//!
//! solves the scenes of FILE (written by `benchmarks/bench_robust.py`; per scene a line
//! `n fx fy cx cy`, then n lines `X Y u v`) and prints per scene one line
//! `seconds r00 r01 … r22 t0 t1 t2 inliers iterations` (`nan` pose and 0 inliers on failure);
//! the time is the median of repeated calls.

#[path = "support/scenes.rs"]
mod scenes;

use nalgebra::Matrix3;
use planarpose::plane::ModelPoints;
use planarpose::rng::SplitMix64;
use planarpose::robust::{solve_ransac, RansacOptions};
use planarpose::Camera;
use std::hint::black_box;
use std::time::Instant;

/// Median time per call of `f`, over blocks of at least `min_seconds`.
fn median_time(mut f: impl FnMut(), min_seconds: f64) -> f64 {
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || start.elapsed().as_secs_f64() < min_seconds {
        let t0 = Instant::now();
        f();
        times.push(t0.elapsed().as_secs_f64());
        if times.len() >= 51 {
            break;
        }
    }
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str) -> Option<T> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
}

fn grid(trials: usize, threshold: f64) {
    let camera = scenes::camera(&[]);
    for &n in &[50usize, 200, 1000] {
        for &ratio in &[0.0, 0.1, 0.3, 0.5, 0.7, 0.8] {
            let mut rng = SplitMix64::new(1000 * n as u64 + (100.0 * ratio) as u64);
            let (mut rot, mut tr, mut secs, mut its) = (vec![], vec![], vec![], vec![]);
            let mut ok = 0usize;
            for trial in 0..trials {
                let s = scenes::scene(&mut rng, &camera, n, ratio, 1.0);
                let mut opts = RansacOptions::default();
                opts.threshold = threshold;
                opts.seed = trial as u64;
                let solve =
                    || solve_ransac(ModelPoints::Planar(&s.model), &s.image, &camera, &opts);
                match solve() {
                    Ok(sol) => {
                        let (r, t) = scenes::pose_error(&sol.solution.best().pose, &s.truth);
                        ok += (r < 1.0) as usize;
                        rot.push(r);
                        tr.push(t);
                        its.push(sol.iterations as f64);
                    }
                    Err(_) => {
                        rot.push(f64::INFINITY);
                        tr.push(f64::INFINITY);
                    }
                }
                secs.push(median_time(|| drop(black_box(solve())), 2e-3));
            }
            let its = if its.is_empty() {
                f64::NAN
            } else {
                median(&mut its)
            };
            println!(
                "{{\"n\": {n}, \"outliers\": {ratio}, \"trials\": {trials}, \"success\": {:.4}, \
                 \"median_rotation_deg\": {:.5}, \"median_translation\": {:.6}, \
                 \"seconds\": {:.4e}, \"iterations\": {its}}}",
                ok as f64 / trials as f64,
                median(&mut rot),
                median(&mut tr),
                median(&mut secs)
            );
        }
    }
}

fn from_file(path: &str, threshold: f64) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("cannot read {path}: {e}"));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let nums = |l: &str| -> Vec<f64> { l.split_whitespace().map(|x| x.parse().unwrap()).collect() };
    let mut index = 0u64;
    while let Some(header) = lines.next() {
        let h = nums(header);
        let n = h[0] as usize;
        let k = Matrix3::new(h[1], 0.0, h[3], 0.0, h[2], h[4], 0.0, 0.0, 1.0);
        let camera = Camera::new(k, &[]).expect("valid camera");
        let (mut model, mut image) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let v = nums(lines.next().expect("truncated scene file"));
            model.push([v[0], v[1]]);
            image.push([v[2], v[3]]);
        }
        let mut opts = RansacOptions::default();
        opts.threshold = threshold;
        opts.seed = index;
        index += 1;
        let solve = || solve_ransac(ModelPoints::Planar(&model), &image, &camera, &opts);
        let seconds = median_time(|| drop(black_box(solve())), 5e-3);
        match solve() {
            Ok(sol) => {
                let p = sol.solution.best().pose;
                let r: Vec<String> = (0..9)
                    .map(|i| format!("{:.17e}", p.r[(i / 3, i % 3)]))
                    .collect();
                let t: Vec<String> = p.t.iter().map(|x| format!("{x:.17e}")).collect();
                println!(
                    "{seconds:.6e} {} {} {} {}",
                    r.join(" "),
                    t.join(" "),
                    sol.num_inliers,
                    sol.iterations
                );
            }
            Err(_) => println!("{seconds:.6e} {} 0 0", ["nan"; 12].join(" ")),
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let threshold = arg(&args, "--threshold").unwrap_or(2.0);
    match arg::<String>(&args, "--scenes") {
        Some(path) => from_file(&path, threshold),
        None => grid(arg(&args, "--trials").unwrap_or(100), threshold),
    }
}
