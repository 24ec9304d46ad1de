//! Pose covariance: seeded Monte Carlo coverage of the 95 % χ²₆ ellipsoid (2000 trials per
//! configuration, `examples/support/coverage.rs`, the README's table), the noise estimate,
//! the §3.2 closed form against σ²(JᵀJ)⁻¹, the rvec parametrisation against finite
//! differences of Monte Carlo poses, ROS's layout and the typed errors.

#[path = "../examples/support/coverage.rs"]
mod coverage;

use nalgebra::{Matrix6, Vector3};
use planarpose::covariance::{
    local_transform_covariance, pose_covariance, pose_difference, rotation_to_rpy, rpy_jacobian,
    to_ros, CovarianceOptions,
};
use planarpose::plane::ModelPoints;
use planarpose::pose::rvec_to_rotation;
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{solve, solve_square, square_object_points, Candidate, Error, Pose, SolveOptions};

const TRIALS: usize = 2000;

#[test]
fn coverage_is_95_percent_in_every_configuration() {
    // The two-branch covariance (`solution_covariances`) in every configuration; σ²(JᵀJ)⁻¹
    // alone where a view is far from the fold of the ambiguity. Near the fold (a small or
    // distant target seen nearly face on) the reprojection error is quadratic in the tilt and
    // σ²(JᵀJ)⁻¹ alone is too small along it: there the other branch's term is what brings the
    // coverage to 95 %, and elsewhere it changes nothing.
    for (c, single_suffices) in coverage::CONFIGS {
        let r = coverage::run(c, TRIALS, c.name);
        println!(
            "{}: two-branch {:.1} %, σ²(JᵀJ)⁻¹ alone {:.1} %",
            c.name,
            100.0 * r.ml,
            100.0 * r.single
        );
        assert!(
            (0.93..=0.97).contains(&r.ml),
            "{}: coverage {:.3}",
            c.name,
            r.ml
        );
        if *single_suffices {
            assert!(
                (0.93..=0.97).contains(&r.single),
                "{}: {:.3}",
                c.name,
                r.single
            );
            assert!(
                (r.ml - r.single).abs() <= 0.01,
                "{}: {:.3} vs {:.3}",
                c.name,
                r.ml,
                r.single
            );
        } else {
            assert!(
                r.single < 0.93 && r.ml - r.single >= 0.02,
                "{}: {:.3} vs {:.3}",
                c.name,
                r.ml,
                r.single
            );
        }
    }
}

/// The candidate on the true branch.
fn nearest<'a>(candidates: &'a [Candidate], truth: &Pose) -> &'a Candidate {
    candidates
        .iter()
        .min_by(|a, b| {
            a.pose
                .rotation_distance(truth)
                .total_cmp(&b.pose.rotation_distance(truth))
        })
        .unwrap()
}

fn board_scene(
    rng: &mut SplitMix64,
    n: usize,
    depth: f64,
    sigma: f64,
) -> (Vec<[f64; 3]>, Vec<[f64; 2]>, Pose) {
    let camera = coverage::camera(false);
    let truth = Pose::new(
        rvec_to_rotation(&Vector3::new(0.5, 0.3, 0.2)),
        Vector3::new(0.05, -0.02, depth),
    );
    let obj: Vec<[f64; 3]> = (0..n)
        .map(|_| [rng.range(-0.15, 0.15), rng.range(-0.15, 0.15), 0.0])
        .collect();
    let img = obj
        .iter()
        .map(|p| {
            let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
            [x.x + sigma * rng.normal(), x.y + sigma * rng.normal()]
        })
        .collect();
    (obj, img, truth)
}

#[test]
fn the_covariance_is_over_rvec_as_a_monte_carlo_of_rvecs_shows() {
    // A large rotation (|rvec| = 2.4 rad), where rvec and the right perturbation differ by
    // J_r: the sample covariance of the ML rvecs matches the reported one; the covariance of
    // δω (before the J_r⁻¹ mapping) does not.
    let camera = coverage::camera(false);
    let mut rng = SplitMix64::from_name("the_covariance_is_over_rvec");
    let truth = Pose::new(
        rvec_to_rotation(&Vector3::new(2.0, -1.0, 0.8)),
        Vector3::new(0.02, 0.01, 0.8),
    );
    let obj: Vec<[f64; 3]> = (0..30)
        .map(|_| [rng.range(-0.15, 0.15), rng.range(-0.15, 0.15), 0.0])
        .collect();
    let clean: Vec<[f64; 2]> = obj
        .iter()
        .map(|p| {
            let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
            [x.x, x.y]
        })
        .collect();
    let model = ModelPoints::Spatial(&obj);
    let reference = pose_covariance(
        &truth,
        model,
        Observations::Pixels {
            camera: &camera,
            points: &clean,
        },
        &CovarianceOptions::with_sigma(1.0),
    )
    .unwrap();
    let mut sample = Matrix6::zeros();
    let trials = 4000;
    for _ in 0..trials {
        let img: Vec<[f64; 2]> = clean
            .iter()
            .map(|p| [p[0] + rng.normal(), p[1] + rng.normal()])
            .collect();
        let s = solve(
            model,
            &img,
            &camera,
            &SolveOptions::default().with_refine(true),
        )
        .unwrap();
        let best = nearest(&s.candidates, &truth);
        let e = pose_difference(&best.pose, &truth);
        sample += e * e.transpose() / trials as f64;
    }
    for i in 0..6 {
        let ratio = (sample[(i, i)] / reference.covariance[(i, i)]).sqrt();
        println!("std ratio {i}: {ratio:.3}");
        assert!((ratio - 1.0).abs() < 0.06, "coordinate {i}: ratio {ratio}");
    }
    // Without the J_r⁻¹ mapping the rotation block would be off by far more than that.
    let jr = planarpose::covariance::right_jacobian(&truth.rvec());
    let omega = jr * reference.covariance.fixed_view::<3, 3>(0, 0) * jr.transpose();
    let off = (0..3)
        .map(|i| ((omega[(i, i)] / sample[(i, i)]).sqrt() - 1.0).abs())
        .fold(0.0, f64::max);
    assert!(off > 0.15, "{off}");
}

#[test]
fn sigma_is_estimated_from_the_residuals_when_not_given() {
    let camera = coverage::camera(false);
    let mut rng = SplitMix64::from_name("sigma_is_estimated");
    let (obj, img, _) = board_scene(&mut rng, 200, 1.0, 0.7);
    let obs = Observations::Pixels {
        camera: &camera,
        points: &img,
    };
    let s = solve(
        ModelPoints::Spatial(&obj),
        &img,
        &camera,
        &SolveOptions::default(),
    )
    .unwrap();
    let est = pose_covariance(
        &s.best().pose,
        ModelPoints::Spatial(&obj),
        obs,
        &CovarianceOptions::default(),
    )
    .unwrap();
    assert!(est.sigma_estimated && est.dof == 394);
    assert!((est.sigma - 0.7).abs() < 0.05, "σ̂ = {}", est.sigma);
    let given = pose_covariance(
        &s.best().pose,
        ModelPoints::Spatial(&obj),
        obs,
        &CovarianceOptions::with_sigma(0.7),
    )
    .unwrap();
    assert!(!given.sigma_estimated && given.sigma == 0.7);
    // Same pose, covariances in the ratio of the σ².
    assert!((given.pose.t - est.pose.t).norm() < 1e-12);
    let k = (est.sigma / 0.7).powi(2);
    assert!((est.covariance - given.covariance * k).norm() < 1e-9 * given.covariance.norm());
}

#[test]
fn a_square_marker_needs_sigma() {
    let camera = coverage::camera(false);
    let side = 0.1;
    let truth = Pose::new(
        rvec_to_rotation(&Vector3::new(0.3, 0.2, 0.1)),
        Vector3::new(0.0, 0.0, 0.5),
    );
    let obj = square_object_points(side);
    let img: Vec<[f64; 2]> = obj
        .iter()
        .map(|p| {
            let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
            [x.x + 0.3, x.y - 0.2]
        })
        .collect();
    let s = solve_square(&[img[0], img[1], img[2], img[3]], side, &camera).unwrap();
    let obs = Observations::Pixels {
        camera: &camera,
        points: &img,
    };
    let m = ModelPoints::Spatial(&obj);
    assert_eq!(
        pose_covariance(&s.best().pose, m, obs, &CovarianceOptions::default()),
        Err(Error::SigmaRequired { dof: 2 })
    );
    let c = pose_covariance(&s.best().pose, m, obs, &CovarianceOptions::with_sigma(0.5)).unwrap();
    assert_eq!(c.dof, 2);
    assert!(c.covariance.cholesky().is_some());
    assert!(matches!(
        pose_covariance(&s.best().pose, m, obs, &CovarianceOptions::with_sigma(-1.0)),
        Err(Error::InvalidOption(_))
    ));
    assert!(matches!(
        local_transform_covariance(&s.best().pose, m, obs, 0.0),
        Err(Error::InvalidOption(_))
    ));
}

#[test]
fn the_local_transform_closed_form_matches_the_ml_covariance() {
    let camera = coverage::camera(false);
    let mut rng = SplitMix64::from_name("the_local_transform_closed_form");
    for depth in [1.0, 4.0, 20.0] {
        let (obj, img, truth) = board_scene(&mut rng, 100, depth, 0.01);
        let m = ModelPoints::Spatial(&obj);
        let obs = Observations::Pixels {
            camera: &camera,
            points: &img,
        };
        let s = solve(m, &img, &camera, &SolveOptions::default()).unwrap();
        let c = nearest(&s.candidates, &truth);
        let ml = pose_covariance(&c.pose, m, obs, &CovarianceOptions::with_sigma(1.0)).unwrap();
        let lt = local_transform_covariance(&c.pose, m, obs, 1.0).unwrap();
        assert_eq!(lt.pose, c.pose);
        for i in 0..6 {
            let ratio = (lt.covariance[(i, i)] / ml.covariance[(i, i)]).sqrt();
            assert!(
                (ratio - 1.0).abs() < 0.1,
                "depth {depth} coordinate {i}: {ratio}"
            );
        }
    }
}

#[test]
fn ros_layout_and_rpy_block() {
    let camera = coverage::camera(false);
    let mut rng = SplitMix64::from_name("ros_layout_and_rpy_block");
    let (obj, img, _) = board_scene(&mut rng, 50, 1.0, 0.5);
    let m = ModelPoints::Spatial(&obj);
    let obs = Observations::Pixels {
        camera: &camera,
        points: &img,
    };
    let s = solve(m, &img, &camera, &SolveOptions::default()).unwrap();
    let c = pose_covariance(&s.best().pose, m, obs, &CovarianceOptions::with_sigma(0.5)).unwrap();
    let ros = to_ros(&c.pose, &c.covariance).unwrap();
    assert_eq!(ros.position, [c.pose.t.x, c.pose.t.y, c.pose.t.z]);
    let rpy = rotation_to_rpy(&c.pose.r);
    assert_eq!(ros.rpy, [rpy.x, rpy.y, rpy.z]);
    let j = rpy_jacobian(&c.pose.rvec()).unwrap();
    for r in 0..6 {
        for k in 0..6 {
            let expected = match (r < 3, k < 3) {
                (true, true) => c.covariance[(r + 3, k + 3)],
                (false, false) => {
                    (j * c.covariance.fixed_view::<3, 3>(0, 0) * j.transpose())[(r - 3, k - 3)]
                }
                (true, false) => {
                    (c.covariance.fixed_view::<3, 3>(3, 0) * j.transpose())[(r, k - 3)]
                }
                (false, true) => (j * c.covariance.fixed_view::<3, 3>(0, 3))[(r - 3, k)],
            };
            assert!(
                (ros.covariance[6 * r + k] - expected).abs() <= 1e-12 * c.covariance.norm(),
                "({r}, {k})"
            );
            assert_eq!(ros.covariance[6 * r + k], ros.covariance[6 * k + r]);
        }
    }
}

#[test]
fn the_other_branch_is_folded_in_only_where_the_data_allow_it() {
    let camera = coverage::camera(false);
    let side = 0.1;
    let obj = square_object_points(side);
    let m = ModelPoints::Spatial(&obj);
    let mut rng = SplitMix64::from_name("the_other_branch_is_folded_in");
    let mut weight = |tilt_deg: f64, depth: f64| {
        let truth = Pose::new(
            rvec_to_rotation(&Vector3::new(tilt_deg.to_radians(), 0.0, 0.3)),
            Vector3::new(0.01, 0.0, depth),
        );
        let img: Vec<[f64; 2]> = obj
            .iter()
            .map(|p| {
                let x = camera.project(&truth.transform(&Vector3::new(p[0], p[1], p[2])));
                [x.x + 0.2 * rng.normal(), x.y + 0.2 * rng.normal()]
            })
            .collect();
        let s = solve_square(&[img[0], img[1], img[2], img[3]], side, &camera).unwrap();
        let obs = Observations::Pixels {
            camera: &camera,
            points: &img,
        };
        let c = planarpose::covariance::solution_covariances(
            &s.candidates,
            m,
            obs,
            &CovarianceOptions::with_sigma(0.2),
        )
        .unwrap();
        let plain =
            pose_covariance(&s.best().pose, m, obs, &CovarianceOptions::with_sigma(0.2)).unwrap();
        // The best candidate's weight is below 1/2, the other's above; the matrix grows by p·ddᵀ.
        assert!(c[0].branch_weight <= 0.5 + 1e-12 && c[1].branch_weight >= 0.5 - 1e-12);
        let d = pose_difference(&c[1].pose, &c[0].pose);
        let expected = plain.covariance + d * d.transpose() * c[0].branch_weight;
        assert!((c[0].covariance - expected).norm() <= 1e-6 * expected.norm());
        c[0].branch_weight
    };
    // A near, oblique marker: the other branch is excluded by the data.
    assert!(weight(45.0, 0.4) < 1e-9);
    // A distant marker seen face on: the two branches fit about equally.
    assert!(weight(3.0, 2.5) > 0.2);
}
