//! Time per pose of the IPPE core, single thread, seeded synthetic scenes.
//!
//! `cargo bench -p planarpose --bench ippe -- --warm-up-time 1 --measurement-time 3`
//!
//! Times are CPU time of the benchmark thread (`support/cpu_time.rs`), robust to a shared machine.
//!
//! * `square`, `square_distorted`, `square_k8`: `solve_square` with a camera without
//!   distortion, with OpenCV 5-coefficient and with 8-coefficient (rational) distortion (both
//!   candidates with their RMS through the camera).
//! * `square_batch/{none,k5}/single` and `.../batch`: M = 10⁴ markers (tilt up to 60°), one
//!   `solve_square` call per marker against one `solve_square_batch` call (the four-lane
//!   kernel); divide by 10⁴ for the time per marker.
//! * `ippe_vj`: Algorithm 1 alone.
//! * `points/{ho,dlt}/n`: `solve` on n random points in pixels through a camera without
//!   distortion, n = 4, 10, 50, 500, 1000.
//! * `points_distorted/{ho,dlt}/n`: the same with OpenCV 5-coefficient distortion and 0.5 px
//!   pixel noise, n = 10, 100, 500 (undistortion of every point and scoring of both candidates
//!   through the distortion model are part of the time).

#[path = "support/cpu_time.rs"]
mod cpu_time;
use cpu_time::ThreadCpuTime;
use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};

// The benchmarks time the same cameras the tests check.
#[path = "../tests/common/mod.rs"]
mod common;
use common::camera;
use nalgebra::{Matrix2, Rotation3, Unit, Vector2, Vector3};
use planarpose::rng::SplitMix64;
use planarpose::{
    ippe, solve, solve_square, solve_square_batch, square_object_points, Camera, Error,
    HomographyMethod, ModelPoints, Pose, Result, Solution, SolveOptions,
};

/// A plane facing the camera with a random tilt up to 60°, at depth 3–6 target widths.
fn pose(rng: &mut SplitMix64) -> Pose {
    let ray = Vector3::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3), 1.0);
    let align = Rotation3::rotation_between(&Vector3::z(), &ray.normalize()).unwrap();
    let a = rng.range(0.0, std::f64::consts::TAU);
    let tilt = Rotation3::from_axis_angle(
        &Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0)),
        rng.range(0.0, 60f64.to_radians()),
    );
    let spin =
        Rotation3::from_axis_angle(&Vector3::z_axis(), rng.range(0.0, std::f64::consts::TAU));
    Pose::new(
        align.matrix() * tilt.matrix() * spin.matrix(),
        ray * rng.range(3.0, 6.0),
    )
}

fn project(pose: &Pose, cam: &Camera, p: &[f64; 3]) -> [f64; 2] {
    let x = cam.project(&pose.transform(&Vector3::new(p[0], p[1], p[2])));
    [x.x, x.y]
}

/// A set of scenes to cycle through, so that branch prediction does not learn one input.
const SCENES: usize = 64;

/// `count` markers of side `side` seen by `cam` at [`pose`]s drawn from the seed `name`.
fn square_markers(name: &str, count: usize, side: f64, cam: &Camera) -> Vec<[[f64; 2]; 4]> {
    let mut rng = SplitMix64::from_name(name);
    let obj = square_object_points(side);
    (0..count)
        .map(|_| {
            let mut p = pose(&mut rng);
            p.t *= side;
            obj.map(|o| project(&p, cam, &o))
        })
        .collect()
}

fn bench_square(c: &mut Criterion<ThreadCpuTime>) {
    let k8 = Camera::new(
        camera(false).k,
        &[0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04],
    )
    .unwrap();
    for (cam, name) in [
        (camera(false), "square"),
        (camera(true), "square_distorted"),
        (k8, "square_k8"),
    ] {
        let side = 0.1;
        let corners = square_markers(&format!("bench_{name}"), SCENES, side, &cam);
        let mut i = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % SCENES;
                solve_square(black_box(&corners[i]), black_box(side), &cam).unwrap()
            })
        });
    }
}

/// Markers per batch of `bench_square_batch`.
const BATCH: usize = 10_000;

fn bench_square_batch(c: &mut Criterion<ThreadCpuTime>) {
    for (cam, name) in [(camera(false), "none"), (camera(true), "k5")] {
        let side = 0.1;
        let corners = square_markers(&format!("bench_square_batch_{name}"), BATCH, side, &cam);
        let mut out: Vec<Result<Solution>> = vec![Err(Error::CoincidentPoints); BATCH];
        let mut g = c.benchmark_group(format!("square_batch/{name}"));
        g.sample_size(20);
        g.bench_function("single", |b| {
            b.iter(|| {
                for (c, o) in corners.iter().zip(out.iter_mut()) {
                    *o = solve_square(black_box(c), black_box(side), &cam);
                }
            })
        });
        // Whether the batch ran (a filter may skip it, and `--list` runs nothing).
        let mut ran = false;
        g.bench_function("batch", |b| {
            ran = true;
            b.iter(|| solve_square_batch(black_box(&corners), black_box(side), &cam, &mut out))
        });
        g.finish();
        assert!(!ran || out.iter().all(|r| r.is_ok()));
    }
}

fn bench_ippe_vj(c: &mut Criterion<ThreadCpuTime>) {
    let mut rng = SplitMix64::from_name("bench_ippe_vj");
    let inputs: Vec<(Vector2<f64>, Matrix2<f64>)> = (0..SCENES)
        .map(|_| {
            let p = pose(&mut rng);
            let (r, t) = (p.r, p.t);
            let v = Vector2::new(t.x / t.z, t.y / t.z);
            let j = Matrix2::new(
                r[(0, 0)] - v.x * r[(2, 0)],
                r[(0, 1)] - v.x * r[(2, 1)],
                r[(1, 0)] - v.y * r[(2, 0)],
                r[(1, 1)] - v.y * r[(2, 1)],
            ) / t.z;
            (v, j)
        })
        .collect();
    let mut i = 0;
    c.bench_function("ippe_vj", |b| {
        b.iter(|| {
            i = (i + 1) % SCENES;
            let (v, j) = &inputs[i];
            ippe(black_box(v), black_box(j)).unwrap()
        })
    });
}

/// Model points on z = 0 and their image points.
type PlanarCorrespondences = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// Scenes with Gaussian pixel noise of `sigma` px (0: exact projections, which make HO run its
/// noise-free polishing pass — its worst case).
fn scenes_with_noise(name: &str, n: usize, cam: &Camera, sigma: f64) -> Vec<PlanarCorrespondences> {
    let mut rng = SplitMix64::from_name(name);
    (0..SCENES.min(16))
        .map(|_| {
            let p = pose(&mut rng);
            let m: Vec<[f64; 2]> = (0..n)
                .map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)])
                .collect();
            let px = m
                .iter()
                .map(|q| {
                    let x = project(&p, cam, &[q[0], q[1], 0.0]);
                    [x[0] + sigma * rng.normal(), x[1] + sigma * rng.normal()]
                })
                .collect();
            (m, px)
        })
        .collect()
}

fn bench_points(c: &mut Criterion<ThreadCpuTime>) {
    for (distorted, sigma, sizes) in [
        (false, 0.0, &[4usize, 10, 50, 500, 1000][..]),
        (false, 0.5, &[10, 500][..]),
        (true, 0.5, &[10, 100, 500][..]),
    ] {
        let cam = camera(distorted);
        let group_name = match (distorted, sigma > 0.0) {
            (true, _) => "points_distorted",
            (false, true) => "points_noisy_0.5px",
            (false, false) => "points",
        };
        let mut g = c.benchmark_group(group_name);
        for &n in sizes {
            let data = scenes_with_noise(
                &format!("bench_points_{n}_{distorted}_{sigma}"),
                n,
                &cam,
                sigma,
            );
            for (h, tag) in [
                (HomographyMethod::HarkerOLeary, "ho"),
                (HomographyMethod::Dlt, "dlt"),
            ] {
                let opts = SolveOptions::default().with_homography(h);
                let mut i = 0;
                g.bench_with_input(BenchmarkId::new(tag, n), &n, |b, _| {
                    b.iter(|| {
                        i = (i + 1) % data.len();
                        let (m, px) = &data[i];
                        solve(
                            ModelPoints::Planar(black_box(m)),
                            black_box(px),
                            &cam,
                            &opts,
                        )
                        .unwrap()
                    })
                });
            }
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = bench_square, bench_square_batch, bench_ippe_vj, bench_points
}
criterion_main!(benches);
