//! Time per point of the camera model, single thread: undistortion (`Camera::normalize_all`,
//! pixels → undistorted normalised coordinates) and projection (`Camera::denormalize`,
//! normalised → pixels) for each lens model the crate supports.
//!
//! `cargo bench -p planarpose --bench camera -- --warm-up-time 1 --measurement-time 3`
//!
//! Times are CPU time of the benchmark thread (`support/cpu_time.rs`), robust to a shared machine.
//!
//! Criterion reports time per batch of `POINTS` points and, through its throughput setting,
//! points per second; divide to get ns per point. The points cover a 640 × 480 image of a camera
//! with f ≈ 800 px (fisheye: f = 285 px, up to 80° off axis), drawn once with a fixed seed.
//! The undistortion of each is checked against the points it came from by the tests
//! (`tests/camera*.rs`); here only the time is measured.

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nalgebra::{Matrix3, Vector2};
use planarpose::rng::SplitMix64;
use planarpose::Camera;

const POINTS: usize = 1024;

/// Where the timed points lie: a rectangle of the normalised plane, or a cone of directions.
#[derive(Clone, Copy)]
enum Field {
    /// `|x| ≤ w`, `|y| ≤ 0.75·w`.
    Rectangle(f64),
    /// Up to this angle off the optical axis, in degrees.
    Cone(f64),
}

/// The lens models timed: a name, the camera and the field its points cover.
fn cameras() -> Vec<(&'static str, Camera, Field)> {
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let opencv: [(&'static str, &[f64]); 4] = [
        ("none", &[]),
        ("k5", &[-0.21, 0.05, 8e-4, -6e-4, 0.012]),
        (
            "k8_rational",
            &[0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04],
        ),
        (
            "k14_prism_tilt",
            &[
                0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04, 1e-3, -2e-4, 8e-4, 1e-4, 0.01,
                -0.008,
            ],
        ),
    ];
    let mut out: Vec<_> = opencv
        .into_iter()
        .map(|(name, d)| (name, Camera::new(k, d).unwrap(), Field::Rectangle(0.4)))
        .collect();
    let fisheye_k = Matrix3::new(285.0, 0.0, 320.0, 0.0, 285.0, 240.0, 0.0, 0.0, 1.0);
    out.push((
        "fisheye",
        Camera::fisheye(fisheye_k, [0.05, -0.01, 0.003, -0.0005]).unwrap(),
        Field::Cone(80.0),
    ));
    out
}

/// `POINTS` undistorted normalised points spread over the field, and their pixels.
fn field(cam: &Camera, field: Field, name: &str) -> (Vec<Vector2<f64>>, Vec<[f64; 2]>) {
    let mut rng = SplitMix64::from_name(name);
    let q: Vec<Vector2<f64>> = (0..POINTS)
        .map(|_| match field {
            Field::Rectangle(w) => Vector2::new(rng.range(-w, w), rng.range(-0.75 * w, 0.75 * w)),
            Field::Cone(deg) => {
                let theta = rng.range(0.0, deg.to_radians());
                let phi = rng.range(0.0, std::f64::consts::TAU);
                Vector2::new(phi.cos(), phi.sin()) * theta.tan()
            }
        })
        .collect();
    let px = q
        .iter()
        .map(|p| {
            let x = cam.denormalize(*p);
            [x.x, x.y]
        })
        .collect();
    (q, px)
}

fn bench_camera(c: &mut Criterion<ThreadCpuTime>) {
    let mut undistort = c.benchmark_group("normalize_all");
    undistort.throughput(Throughput::Elements(POINTS as u64));
    let mut out = Vec::with_capacity(POINTS);
    for (name, cam, f) in cameras() {
        let (_, px) = field(&cam, f, name);
        undistort.bench_with_input(BenchmarkId::from_parameter(name), &px, |b, px| {
            b.iter(|| {
                cam.normalize_all(black_box(px), &mut out).unwrap();
                black_box(out[0])
            })
        });
    }
    undistort.finish();

    let mut project = c.benchmark_group("denormalize");
    project.throughput(Throughput::Elements(POINTS as u64));
    for (name, cam, f) in cameras() {
        let (q, _) = field(&cam, f, name);
        project.bench_with_input(BenchmarkId::from_parameter(name), &q, |b, q| {
            b.iter(|| {
                let mut s = Vector2::zeros();
                for p in black_box(q) {
                    s += cam.denormalize(*p);
                }
                s
            })
        });
    }
    project.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = bench_camera
}
criterion_main!(benches);
