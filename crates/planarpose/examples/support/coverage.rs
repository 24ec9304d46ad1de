//! Seeded Monte Carlo of the pose covariance, shared by `tests/covariance.rs` and the
//! `coverage` example (which prints the README's table): for each configuration, draw a true
//! pose and noisy pixels, solve, take the candidate on the true branch, and count how often
//! the truth lies inside the 95 % χ²₆ ellipsoid of its covariance.
#![allow(dead_code)]

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use planarpose::covariance::{
    local_transform_covariance, pose_covariance, solution_covariances, CovarianceOptions,
};
use planarpose::plane::ModelPoints;
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{solve, solve_square, square_object_points, Camera, Pose, SolveOptions};

/// 95 % quantile of χ²₆.
pub const CHI2_6_95: f64 = 12.591_587_243_743_977;

/// One Monte Carlo configuration.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub name: &'static str,
    /// `None`: a square marker of side `size`; `Some(n)`: n points uniform on a `size` square.
    pub points: Option<usize>,
    pub size: f64,
    pub depth: (f64, f64),
    /// Tilt of the plane to the line of sight, degrees.
    pub tilt: (f64, f64),
    pub sigma_px: f64,
    pub distortion: bool,
    /// σ estimated from the residuals (else given).
    pub estimate_sigma: bool,
}

const fn square(
    name: &'static str,
    depth: (f64, f64),
    tilt: (f64, f64),
    sigma_px: f64,
    distortion: bool,
) -> Config {
    Config {
        name,
        points: None,
        size: 0.1,
        depth,
        tilt,
        sigma_px,
        distortion,
        estimate_sigma: false,
    }
}

const fn board(
    name: &'static str,
    n: usize,
    depth: (f64, f64),
    distortion: bool,
    estimate_sigma: bool,
) -> Config {
    Config {
        name,
        points: Some(n),
        size: 0.3,
        depth,
        tilt: (0.0, 60.0),
        sigma_px: 1.0,
        distortion,
        estimate_sigma,
    }
}

/// The configurations of the coverage table, and whether σ²(JᵀJ)⁻¹ alone covers 95 ± 2 % there
/// (false near the fold of the ambiguity, where the other branch's term is needed).
pub const CONFIGS: &[(Config, bool)] = &[
    (
        square(
            "square 10 cm, near (0.3-0.6 m: 130-270 px), tilt 0-60°",
            (0.3, 0.6),
            (0.0, 60.0),
            0.5,
            false,
        ),
        true,
    ),
    (
        square(
            "square 10 cm, near, tilt 0-60°, distortion",
            (0.3, 0.6),
            (0.0, 60.0),
            0.5,
            true,
        ),
        true,
    ),
    (
        square(
            "square 10 cm, near and ambiguous (tilt < 20°)",
            (0.3, 0.6),
            (0.0, 20.0),
            0.5,
            false,
        ),
        true,
    ),
    (
        square(
            "square 10 cm, far (1.5-2.5 m: 32-53 px), tilt 30-60°",
            (1.5, 2.5),
            (30.0, 60.0),
            0.2,
            false,
        ),
        true,
    ),
    (
        square(
            "square 10 cm, far, tilt 0-60°",
            (1.5, 2.5),
            (0.0, 60.0),
            0.2,
            false,
        ),
        false,
    ),
    (
        square(
            "square 10 cm, far and ambiguous (tilt < 20°)",
            (1.5, 2.5),
            (0.0, 20.0),
            0.2,
            false,
        ),
        false,
    ),
    (
        board(
            "board n = 10, 30 cm at 0.6-1.2 m",
            10,
            (0.6, 1.2),
            false,
            false,
        ),
        true,
    ),
    (
        board("board n = 10, distortion", 10, (0.6, 1.2), true, false),
        true,
    ),
    (
        board(
            "board n = 100, 30 cm at 0.6-1.2 m",
            100,
            (0.6, 1.2),
            false,
            false,
        ),
        true,
    ),
    (
        board("board n = 100, distortion", 100, (0.6, 1.2), true, false),
        true,
    ),
    (
        board("board n = 100, σ estimated", 100, (0.6, 1.2), false, true),
        true,
    ),
    (
        board(
            "board n = 100, far (3-5 m: 48-80 px)",
            100,
            (3.0, 5.0),
            false,
            false,
        ),
        false,
    ),
];

pub fn camera(distortion: bool) -> Camera {
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0);
    let d: &[f64] = if distortion {
        &[-0.25, 0.08, 1e-3, -5e-4, 0.0]
    } else {
        &[]
    };
    Camera::new(k, d).unwrap()
}

fn pose(rng: &mut SplitMix64, c: &Config) -> Pose {
    let depth = rng.range(c.depth.0, c.depth.1);
    let ray = Vector3::new(rng.range(-0.2, 0.2), rng.range(-0.15, 0.15), 1.0);
    let align = Rotation3::rotation_between(&Vector3::z(), &ray.normalize()).unwrap();
    let spin =
        Rotation3::from_axis_angle(&Vector3::z_axis(), rng.range(0.0, std::f64::consts::TAU));
    let a = rng.range(0.0, std::f64::consts::TAU);
    let tilt = Rotation3::from_axis_angle(
        &Unit::new_normalize(Vector3::new(a.cos(), a.sin(), 0.0)),
        rng.range(c.tilt.0, c.tilt.1).to_radians(),
    );
    Pose::new(*(align * tilt * spin).matrix(), ray * depth)
}

/// Fractions of trials with the truth inside the 95 % ellipsoid: of the two-branch ML covariance
/// and of σ²(JᵀJ)⁻¹ alone at the refined candidate of the true branch, and of the §3.2
/// covariance at the non-refined IPPE candidate of the true branch.
#[derive(Debug, Clone, Copy)]
pub struct Coverage {
    /// `solution_covariances` (σ²(JᵀJ)⁻¹ with the other branch folded in).
    pub ml: f64,
    /// σ²(JᵀJ)⁻¹ alone.
    pub single: f64,
    pub local: f64,
    pub trials: usize,
}

pub fn run(c: &Config, trials: usize, seed: &str) -> Coverage {
    let mut rng = SplitMix64::from_name(seed);
    let camera = camera(c.distortion);
    let (mut inside_ml, mut inside_single, mut inside_local) = (0usize, 0usize, 0usize);
    let square = square_object_points(c.size);
    for _ in 0..trials {
        let truth = pose(&mut rng, c);
        let object: Vec<[f64; 3]> = match c.points {
            None => square.to_vec(),
            Some(n) => (0..n)
                .map(|_| {
                    [
                        rng.range(-c.size / 2.0, c.size / 2.0),
                        rng.range(-c.size / 2.0, c.size / 2.0),
                        0.0,
                    ]
                })
                .collect(),
        };
        let image: Vec<[f64; 2]> = object
            .iter()
            .map(|p| {
                let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
                [
                    x.x + c.sigma_px * rng.normal(),
                    x.y + c.sigma_px * rng.normal(),
                ]
            })
            .collect();
        let model = ModelPoints::Spatial(&object);
        let obs = Observations::Pixels {
            camera: &camera,
            points: &image,
        };
        let raw = match c.points {
            None => solve_square(&[image[0], image[1], image[2], image[3]], c.size, &camera),
            Some(_) => solve(model, &image, &camera, &SolveOptions::default()),
        }
        .expect("solvable scene");
        // The true branch: the candidate nearest the truth.
        let nearest = |cands: &[planarpose::Candidate]| {
            *cands
                .iter()
                .min_by(|a, b| {
                    a.pose
                        .rotation_distance(&truth)
                        .total_cmp(&b.pose.rotation_distance(&truth))
                })
                .unwrap()
        };
        let raw_best = nearest(&raw.candidates);
        let mut opts = CovarianceOptions::default();
        opts.sigma_px = (!c.estimate_sigma).then_some(c.sigma_px);
        let covs = solution_covariances(&raw.candidates, model, obs, &opts).expect("covariance");
        // The true branch: the refined candidate nearest the truth.
        let best = covs
            .iter()
            .min_by(|a, b| {
                a.pose
                    .rotation_distance(&truth)
                    .total_cmp(&b.pose.rotation_distance(&truth))
            })
            .unwrap();
        if best.mahalanobis2(&truth).unwrap() <= CHI2_6_95 {
            inside_ml += 1;
        }
        let single = pose_covariance(&best.pose, model, obs, &opts).expect("covariance");
        if single.mahalanobis2(&truth).unwrap() <= CHI2_6_95 {
            inside_single += 1;
        }
        let local = local_transform_covariance(&raw_best.pose, model, obs, c.sigma_px)
            .expect("local covariance");
        if local.mahalanobis2(&truth).unwrap() <= CHI2_6_95 {
            inside_local += 1;
        }
    }
    Coverage {
        ml: inside_ml as f64 / trials as f64,
        single: inside_single as f64 / trials as f64,
        local: inside_local as f64 / trials as f64,
        trials,
    }
}
