//! Fixed workloads of the camera model, for instruction counting under
//! `valgrind --tool=callgrind` (repeatable on a shared machine, unlike wall-clock time):
//!
//!     cargo build --release -p planarpose --example profile_camera
//!     valgrind --tool=callgrind target/release/examples/profile_camera undistort k5 100
//!     valgrind --tool=callgrind target/release/examples/profile_camera distort k14 100
//!     valgrind --tool=callgrind target/release/examples/profile_camera solve k5 100
//!     valgrind --tool=callgrind target/release/examples/profile_camera refine k5 100
//!
//! Operations: `undistort` (`Camera::normalize_all`), `distort` (`Camera::denormalize`),
//! `construct` (`Camera::new` per call, as the Python binding pays it), `solve` (the IPPE
//! pipeline on 500 points through the camera), `refine` (the same with `refine: true`), `square` (`solve_square` through the camera),
//! `square_batch` (`solve_square_batch` over 1000 such markers per repetition, each with its
//! own noise: instructions per marker = (total − total at 0 repetitions) / (1000 · repetitions)).
//! Each `undistort`/`distort` repetition runs over the same 1000 points of a 640 × 480 image
//! (fisheye: up to 80° off axis); instructions per point = (total − total at 0 repetitions) /
//! (1000 · repetitions).

use nalgebra::{Matrix3, Vector2};
use planarpose::rng::SplitMix64;
use planarpose::{
    solve, solve_square, solve_square_batch, square_object_points, Camera, Error, ModelPoints,
    Pose, SolveOptions,
};
use std::hint::black_box;

const POINTS: usize = 1000;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let op = args.get(1).map(String::as_str).unwrap_or("undistort");
    let model = args.get(2).map(String::as_str).unwrap_or("k5");
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100);
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let rational = [0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04];
    let mut full = [0.0; 14];
    full[..8].copy_from_slice(&rational);
    full[8..].copy_from_slice(&[1e-3, -2e-4, 8e-4, 1e-4, 0.01, -0.008]);
    let cam = match model {
        "none" => Camera::new(k, &[]),
        "k5" => Camera::new(k, &[-0.21, 0.05, 8e-4, -6e-4, 0.012]),
        "k8" => Camera::new(k, &rational),
        "k14" => Camera::new(k, &full),
        "fisheye" => Camera::fisheye(
            Matrix3::new(285.0, 0.0, 320.0, 0.0, 285.0, 240.0, 0.0, 0.0, 1.0),
            [0.05, -0.01, 0.003, -0.0005],
        ),
        other => panic!("unknown model {other}: none, k5, k8, k14, fisheye"),
    }
    .unwrap();
    let mut rng = SplitMix64::new(7);
    let q: Vec<Vector2<f64>> = (0..POINTS)
        .map(|_| {
            if model == "fisheye" {
                let theta = rng.range(0.0, 80f64.to_radians());
                let phi = rng.range(0.0, std::f64::consts::TAU);
                Vector2::new(phi.cos(), phi.sin()) * theta.tan()
            } else {
                Vector2::new(rng.range(-0.4, 0.4), rng.range(-0.3, 0.3))
            }
        })
        .collect();
    let px: Vec<[f64; 2]> = q
        .iter()
        .map(|p| {
            let x = cam.denormalize(*p);
            [x.x, x.y]
        })
        .collect();
    let mut out = Vec::with_capacity(POINTS);
    match op {
        "undistort" => {
            for _ in 0..reps {
                cam.normalize_all(black_box(&px), &mut out).unwrap();
                black_box(&out);
            }
        }
        "distort" => {
            for _ in 0..reps {
                let mut s = Vector2::zeros();
                for p in black_box(&q) {
                    s += cam.denormalize(*p);
                }
                black_box(s);
            }
        }
        "construct" => {
            // Camera::new per call, as a binding that takes K and dist per call pays it.
            for _ in 0..reps * POINTS {
                black_box(
                    Camera::new(black_box(k), black_box(&cam.distortion.coefficients()[..8])).ok(),
                );
            }
        }
        "solve" | "refine" | "square" | "square_batch" => {
            // The whole pipeline through this camera: undistortion, homography, IPPE, both
            // candidates scored in pixels. A plane at 3–4 widths from the camera, 0.5 px noise.
            let square = op.starts_with("square");
            let n = if square { 4 } else { POINTS.min(500) };
            let side = 0.2;
            let model: Vec<[f64; 2]> = if square {
                square_object_points(side)
                    .iter()
                    .map(|p| [p[0], p[1]])
                    .collect()
            } else {
                (0..n)
                    .map(|_| [rng.range(-0.1, 0.1), rng.range(-0.1, 0.1)])
                    .collect()
            };
            let pose = Pose::new(
                *nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.1).matrix(),
                nalgebra::Vector3::new(0.05, -0.03, 0.7),
            );
            let image: Vec<[f64; 2]> = model
                .iter()
                .map(|m| {
                    let x = cam.project(&pose.transform(&nalgebra::Vector3::new(m[0], m[1], 0.0)));
                    [x.x + 0.5 * rng.normal(), x.y + 0.5 * rng.normal()]
                })
                .collect();
            let opts = SolveOptions::default().with_refine(op == "refine");
            if op == "square_batch" {
                let markers: Vec<[[f64; 2]; 4]> = (0..POINTS)
                    .map(|_| {
                        std::array::from_fn(|i| {
                            [image[i][0] + rng.normal(), image[i][1] + rng.normal()]
                        })
                    })
                    .collect();
                let mut out = vec![Err(Error::CoincidentPoints); POINTS];
                for _ in 0..reps {
                    solve_square_batch(black_box(&markers), side, &cam, &mut out);
                    black_box(&out);
                }
                return;
            }
            for _ in 0..reps {
                if op == "square" {
                    let c = [image[0], image[1], image[2], image[3]];
                    black_box(solve_square(black_box(&c), side, &cam).ok());
                } else {
                    black_box(
                        solve(ModelPoints::Planar(black_box(&model)), &image, &cam, &opts).ok(),
                    );
                }
            }
        }
        other => panic!(
            "unknown operation {other}: undistort, distort, construct, solve, refine, square, square_batch"
        ),
    }
}
