//! Seeded synthetic planar scenes with outliers, shared by the robust examples and by
//! `tests/robust.rs` (included with `#[path]`), so the benchmark and the tests pose the same
//! problems: a 640 × 480 camera with f = 800 px, n points uniform on a unit square seen from 1.5
//! to 3 units away (the target spans 270–530 px) with up to 50° of tilt, Gaussian pixel noise,
//! and a given fraction of correspondences replaced by points uniform over the image.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use planarpose::rng::SplitMix64;
use planarpose::{Camera, Pose};

pub const WIDTH: f64 = 640.0;
pub const HEIGHT: f64 = 480.0;

/// One problem: model on z = 0, pixel observations, the truth and which correspondences are
/// outliers.
#[derive(Debug, Clone)]
pub struct Scene {
    pub model: Vec<[f64; 2]>,
    pub image: Vec<[f64; 2]>,
    pub truth: Pose,
    pub outlier: Vec<bool>,
}

/// The scenes' camera: f = 800 px, principal point at the image centre, optional distortion.
pub fn camera(dist: &[f64]) -> Camera {
    Camera::new(
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
        dist,
    )
    .expect("valid camera")
}

fn facing_pose(rng: &mut SplitMix64) -> Pose {
    let depth = rng.range(1.5, 3.0);
    let ray = Vector3::new(rng.range(-0.1, 0.1), rng.range(-0.08, 0.08), 1.0);
    let align = Rotation3::rotation_between(&Vector3::z(), &ray.normalize())
        .unwrap_or_else(Rotation3::identity);
    let spin =
        Rotation3::from_axis_angle(&Vector3::z_axis(), rng.range(0.0, std::f64::consts::TAU));
    let a = rng.range(0.0, std::f64::consts::TAU);
    let tilt = Rotation3::from_axis_angle(
        &Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0)),
        rng.range(0.0, 50f64.to_radians()),
    );
    Pose::new(*(align * tilt * spin).matrix(), ray * depth)
}

/// A scene of `n` correspondences, `round(outlier_ratio · n)` of them outliers, inliers with
/// `noise_px` Gaussian noise per coordinate.
pub fn scene(
    rng: &mut SplitMix64,
    camera: &Camera,
    n: usize,
    outlier_ratio: f64,
    noise_px: f64,
) -> Scene {
    loop {
        let truth = facing_pose(rng);
        let model: Vec<[f64; 2]> = (0..n)
            .map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)])
            .collect();
        let mut image = Vec::with_capacity(n);
        let mut inside = true;
        for m in &model {
            let x = truth.transform(&Vector3::new(m[0], m[1], 0.0));
            let p = camera.project(&x);
            inside &= x.z > 0.0 && (0.0..WIDTH).contains(&p.x) && (0.0..HEIGHT).contains(&p.y);
            image.push([p.x + noise_px * rng.normal(), p.y + noise_px * rng.normal()]);
        }
        if !inside {
            continue;
        }
        let n_out = (outlier_ratio * n as f64).round() as usize;
        let mut outlier = vec![false; n];
        let mut placed = 0;
        while placed < n_out {
            let i = rng.below(n);
            if !outlier[i] {
                outlier[i] = true;
                image[i] = [rng.range(0.0, WIDTH), rng.range(0.0, HEIGHT)];
                placed += 1;
            }
        }
        return Scene {
            model,
            image,
            truth,
            outlier,
        };
    }
}

/// Rotation error in degrees and translation error relative to the distance.
pub fn pose_error(est: &Pose, truth: &Pose) -> (f64, f64) {
    (
        est.rotation_distance(truth).to_degrees(),
        (est.t - truth.t).norm() / truth.t.norm(),
    )
}
