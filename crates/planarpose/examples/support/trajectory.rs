//! Seeded video of a moving square marker with ground truth, shared by `tests/smoothing.rs`
//! and the `smoothing` example: per frame the true pose, the raw pose (IPPE, refined, the
//! candidate on the true branch, the branch choice being the tracker's job) and its covariance
//! with the known noise level; then the constant-velocity filter's output; and the jitter, lag
//! and recovery figures.
#![allow(dead_code)]

use nalgebra::{Matrix3, Matrix6, Vector3};
use planarpose::covariance::{pose_covariance, CovarianceOptions};
use planarpose::plane::ModelPoints;
use planarpose::pose::{rotation_to_rvec, rvec_to_rotation};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::smoothing::{FilterOptions, PoseFilter, UpdateStatus};
use planarpose::{solve_square, square_object_points, Camera, Pose};

pub const FPS: f64 = 30.0;
pub const SIDE: f64 = 0.1;
pub const SIGMA_PX: f64 = 0.5;

pub fn camera() -> Camera {
    Camera::new(
        Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
        &[],
    )
    .unwrap()
}

/// How fast the marker moves.
#[derive(Debug, Clone, Copy)]
pub struct Motion {
    pub degrees_per_second: f64,
    pub metres_per_second: f64,
}

pub const SLOW: Motion = Motion {
    degrees_per_second: 12.0,
    metres_per_second: 0.05,
};
pub const FAST: Motion = Motion {
    degrees_per_second: 48.0,
    metres_per_second: 0.1,
};

/// True poses at constant angular velocity and velocity from
/// a start 0.5 m away, tilted 35°, until frame `stop` (if any), then still. The rotation is
/// mostly about the line of sight (the tilt changes by at most 0.28 × the angle turned), so
/// the marker keeps facing the camera (tilt 10–60° over 3 s of the fast motion).
pub fn truth(
    rng: &mut SplitMix64,
    frames: usize,
    stop: Option<usize>,
    motion: Motion,
) -> Vec<Pose> {
    let omega = Vector3::new(rng.range(-0.2, 0.2), rng.range(-0.2, 0.2), 1.0).normalize()
        * motion.degrees_per_second.to_radians();
    let v = Vector3::new(
        rng.range(-1.0, 1.0),
        rng.range(-1.0, 1.0),
        rng.range(-0.3, 0.3),
    )
    .normalize()
        * motion.metres_per_second;
    let tilt_axis = Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0).normalize();
    let r0 = rvec_to_rotation(&(tilt_axis * 35f64.to_radians()));
    let t0 = Vector3::new(-0.05, 0.0, 0.5);
    (0..frames)
        .map(|k| {
            let time = stop.map_or(k, |s| k.min(s)) as f64 / FPS;
            Pose::new(rvec_to_rotation(&(omega * time)) * r0, t0 + v * time)
        })
        .collect()
}

/// The raw per-frame pose (true branch, ML-refined) and its covariance.
pub fn measure(rng: &mut SplitMix64, camera: &Camera, truth: &Pose) -> (Pose, Matrix6<f64>) {
    let object = square_object_points(SIDE);
    let image: Vec<[f64; 2]> = object
        .iter()
        .map(|p| {
            let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
            [x.x + SIGMA_PX * rng.normal(), x.y + SIGMA_PX * rng.normal()]
        })
        .collect();
    let sol = solve_square(&[image[0], image[1], image[2], image[3]], SIDE, camera).unwrap();
    let obs = Observations::Pixels {
        camera,
        points: &image,
    };
    let opts = CovarianceOptions::with_sigma(SIGMA_PX);
    let covs: Vec<_> = sol
        .candidates
        .iter()
        .map(|c| pose_covariance(&c.pose, ModelPoints::Spatial(&object), obs, &opts).unwrap())
        .collect();
    let best = covs
        .iter()
        .min_by(|a, b| {
            a.pose
                .rotation_distance(truth)
                .total_cmp(&b.pose.rotation_distance(truth))
        })
        .unwrap();
    (best.pose, best.covariance)
}

/// One run: truth, raw and filtered poses, and the filter's statuses.
pub struct Run {
    pub truth: Vec<Pose>,
    pub raw: Vec<Pose>,
    pub filtered: Vec<Pose>,
    pub status: Vec<UpdateStatus>,
}

pub fn run(
    seed: &str,
    frames: usize,
    stop: Option<usize>,
    motion: Motion,
    opts: FilterOptions,
) -> Run {
    let mut rng = SplitMix64::from_name(seed);
    let camera = camera();
    let truth = truth(&mut rng, frames, stop, motion);
    let mut filter = PoseFilter::new(opts).unwrap();
    let (mut raw, mut filtered, mut status) = (vec![], vec![], vec![]);
    for p in &truth {
        let (m, c) = measure(&mut rng, &camera, p);
        filter.predict(1.0 / FPS).unwrap();
        let out = filter.update(&m, &c).unwrap();
        raw.push(m);
        filtered.push(out.pose);
        status.push(out.status);
    }
    Run {
        truth,
        raw,
        filtered,
        status,
    }
}

/// RMS frame-to-frame jitter from `from` on: rotation (radians) and translation (metres) of
/// the estimated increments around the true ones.
pub fn jitter(est: &[Pose], truth: &[Pose], from: usize) -> (f64, f64) {
    let (mut r2, mut t2, mut n) = (0.0, 0.0, 0.0);
    for k in from..est.len() - 1 {
        let de = est[k + 1].r * est[k].r.transpose();
        let dt = truth[k + 1].r * truth[k].r.transpose();
        r2 += rotation_to_rvec(&(de * dt.transpose())).norm_squared();
        t2 += ((est[k + 1].t - est[k].t) - (truth[k + 1].t - truth[k].t)).norm_squared();
        n += 1.0;
    }
    ((r2 / n).sqrt(), (t2 / n).sqrt())
}

/// Lag in frames on constant-velocity motion from `from` on: the `τ` that best explains the
/// error as `−τ·velocity` (rotation, translation).
pub fn lag(est: &[Pose], truth: &[Pose], from: usize) -> (f64, f64) {
    let (mut nr, mut dr, mut nt, mut dt) = (0.0, 0.0, 0.0, 0.0);
    for k in from.max(1)..est.len() {
        let w = rotation_to_rvec(&(truth[k].r * truth[k - 1].r.transpose()));
        let v = truth[k].t - truth[k - 1].t;
        let er = rotation_to_rvec(&(est[k].r * truth[k].r.transpose()));
        let et = est[k].t - truth[k].t;
        nr -= er.dot(&w);
        dr += w.norm_squared();
        nt -= et.dot(&v);
        dt += v.norm_squared();
    }
    (nr / dr, nt / dt)
}

/// Rotation (radians) and translation (metres) error of one frame.
pub fn error(est: &Pose, truth: &Pose) -> (f64, f64) {
    (est.rotation_distance(truth), (est.t - truth.t).norm())
}
