//! Time per call of every pose method (`methods::estimate`, normalised input) at the n of the
//! paper's Table 12, single thread. Prints one JSON object per line:
//! `{"method": …, "n": …, "seconds": …}` — the median over seeded configurations of the time
//! per call. `benchmarks/bench_methods.py` runs this and prints it beside the Python timings.
//!
//!     cargo run --release -p planarpose --example time_methods [-- --quick]

use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::plane::ModelPoints;
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use std::hint::black_box;
use std::time::Instant;

/// A paper-style scene (§4.1, f = 800, w = 300): n points on a square, noisy normalised image.
fn scene(rng: &mut SplitMix64, n: usize) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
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

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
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
                let mut reps = 0u64;
                let start = Instant::now();
                while start.elapsed().as_secs_f64() < min_seconds {
                    black_box(call().ok());
                    reps += 1;
                }
                times.push(start.elapsed().as_secs_f64() / reps as f64);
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
