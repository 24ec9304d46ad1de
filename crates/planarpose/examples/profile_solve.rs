//! Fixed `solve` workloads at a chosen point count, for instruction counting under
//! `valgrind --tool=callgrind` (repeatable on a shared machine, unlike wall-clock time):
//!
//!     cargo build --release -p planarpose --example profile_solve
//!     valgrind --tool=callgrind target/release/examples/profile_solve 4 none 1000
//!     valgrind --tool=callgrind target/release/examples/profile_solve 500 k5 20
//!
//! Arguments: N (points), lens model (`none`, `k5`, `k8` or `fisheye`: the coefficients of
//! `benchmarks/bench_vs_opencv.py`), repetitions, pixel noise (default 0.5 px), number of scenes
//! cycled through (default 1), model layout (`2d`, default, or `3d`: (N, 3) points with z = 0,
//! as the Python binding passes them). Instructions per call = (total − total at 0
//! repetitions) / repetitions. The scenes: random points on a 0.2 × 0.2 plane at 0.7 from the
//! camera under random small rotations, the default options (Harker–O'Leary; the four-point
//! closed form at N = 4).

use nalgebra::{Matrix3, Rotation3, Vector3};
use planarpose::rng::SplitMix64;
use planarpose::{solve, Camera, ModelPoints, Pose, SolveOptions};
use std::hint::black_box;

/// Model points on z = 0 and their pixels.
type Scene = (Vec<[f64; 2]>, Vec<[f64; 2]>);

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(4);
    let model = args.get(2).map(String::as_str).unwrap_or("none");
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100);
    let sigma: f64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0.5);
    let scenes: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(1);
    let spatial = args.get(6).map(String::as_str) == Some("3d");
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let cam = match model {
        "none" => Camera::new(k, &[]),
        "k5" => Camera::new(k, &[-0.21, 0.05, 8e-4, -6e-4, 0.012]),
        "k8" => Camera::new(k, &[0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04]),
        "fisheye" => Camera::fisheye(k, [0.05, -0.01, 0.003, -0.0005]),
        other => panic!("unknown model {other}: none, k5, k8, fisheye"),
    }
    .unwrap();
    let mut rng = SplitMix64::new(11);
    let data: Vec<Scene> = (0..scenes)
        .map(|s| {
            let points: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)])
                .collect();
            let (a, b, c) = if s == 0 {
                (0.3, -0.2, 0.1)
            } else {
                (
                    rng.range(-0.6, 0.6),
                    rng.range(-0.6, 0.6),
                    rng.range(-3.0, 3.0),
                )
            };
            let pose = Pose::new(
                *Rotation3::from_euler_angles(a, b, c).matrix(),
                Vector3::new(0.05, -0.03, 0.7),
            );
            let image: Vec<[f64; 2]> = points
                .iter()
                .map(|m| {
                    let x = cam.project(&pose.transform(&Vector3::new(m[0], m[1], 0.0)));
                    [x.x + sigma * rng.normal(), x.y + sigma * rng.normal()]
                })
                .collect();
            (points, image)
        })
        .collect();
    let spatial_points: Vec<Vec<[f64; 3]>> = data
        .iter()
        .map(|(p, _)| p.iter().map(|m| [m[0], m[1], 0.0]).collect())
        .collect();
    let opts = SolveOptions::default();
    for r in 0..reps {
        let (points, image) = &data[r % scenes];
        let model = if spatial {
            ModelPoints::Spatial(black_box(&spatial_points[r % scenes]))
        } else {
            ModelPoints::Planar(black_box(points))
        };
        black_box(solve(model, image, &cam, &opts).ok());
    }
}
