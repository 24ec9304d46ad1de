//! Fixed workloads of the two hot paths, for instruction counting under
//! `valgrind --tool=callgrind` (repeatable on a shared machine, unlike wall-clock time):
//!
//!     cargo build --release -p planarpose --example profile_paths
//!     valgrind --tool=callgrind target/release/examples/profile_paths square 10000
//!     valgrind --tool=callgrind target/release/examples/profile_paths n500 100
//!     valgrind --tool=callgrind target/release/examples/profile_paths n4 10000

use nalgebra::Matrix3;
use planarpose::rng::SplitMix64;
use planarpose::{solve, solve_square, Camera, ModelPoints, SolveOptions};
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("square");
    let reps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let cam = Camera::new(
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
        &[],
    )
    .unwrap();
    let mut rng = SplitMix64::new(1);
    match which {
        "square" => {
            let corners = [
                [300.3, 201.1],
                [341.2, 199.8],
                [342.0, 239.7],
                [299.1, 241.0],
            ];
            for _ in 0..reps {
                black_box(solve_square(black_box(&corners), 0.05, &cam).ok());
            }
        }
        _ => {
            // "n500" (default), or "nK" for K points.
            let n: usize = which
                .strip_prefix('n')
                .and_then(|k| k.parse().ok())
                .unwrap_or(500);
            let model: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)])
                .collect();
            let image: Vec<[f64; 2]> = model
                .iter()
                .map(|p| {
                    [
                        320.0 + 800.0 * (p[0] + 0.02) / (1.0 + 0.3 * p[1]) + rng.normal() * 0.5,
                        240.0 + 800.0 * p[1] / (1.0 + 0.3 * p[1]) + rng.normal() * 0.5,
                    ]
                })
                .collect();
            let opts = SolveOptions::default();
            for _ in 0..reps {
                black_box(solve(ModelPoints::Planar(black_box(&model)), &image, &cam, &opts).ok());
            }
        }
    }
}
