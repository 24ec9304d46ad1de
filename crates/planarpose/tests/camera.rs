//! The lens models' own contracts (seeded from each test's name): the analytic Jacobians match
//! finite differences; undistortion reproduces its input to a few ulps and round-trips to 1e-12
//! up to close to the fold-over radius of strong lenses, and fails (naming the point) beyond
//! it; the lockstep batch path gives what the one-point path gives; poses are recovered exactly
//! through fisheye projections. Values against OpenCV itself are in `camera_opencv.rs`.

mod common;

use common::*;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use planarpose::refine::projection_residual;
use planarpose::rng::SplitMix64;
use planarpose::{
    solve, solve_square, square_object_points, Camera, Distortion, Error, LensModel, ModelPoints,
    Pose, SolveOptions,
};

fn k() -> Matrix3<f64> {
    Matrix3::new(800.0, 1.5, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0)
}

/// One lens of every kernel: polynomial (5), rational (8), thin prism (12), tilt (14), fisheye.
fn lenses() -> Vec<(&'static str, Distortion)> {
    let full = [
        0.35, -0.12, 6e-4, -9e-4, 0.02, 0.62, -0.08, 0.04, 1e-3, -2e-4, 8e-4, 1e-4, 0.01, -0.008,
    ];
    vec![
        (
            "k5",
            Distortion::from_slice(&[-0.21, 0.05, 8e-4, -6e-4, 0.012]).unwrap(),
        ),
        ("k8", Distortion::from_slice(&full[..8]).unwrap()),
        ("k12", Distortion::from_slice(&full[..12]).unwrap()),
        ("k14", Distortion::from_slice(&full).unwrap()),
        (
            "fisheye",
            Distortion::fisheye([0.05, -0.01, 0.003, -0.0005]).unwrap(),
        ),
    ]
}

/// A random undistorted normalised point: up to `r` from the axis.
fn point_in_disc(rng: &mut SplitMix64, r: f64) -> Vector2<f64> {
    let a = rng.range(0.0, std::f64::consts::TAU);
    Vector2::new(a.cos(), a.sin()) * r * rng.uniform().sqrt()
}

fn central_difference(f: impl Fn(Vector2<f64>) -> Vector2<f64>, p: Vector2<f64>) -> Matrix2<f64> {
    let h = 1e-6 * (1.0 + p.norm());
    let cx = (f(p + Vector2::new(h, 0.0)) - f(p - Vector2::new(h, 0.0))) / (2.0 * h);
    let cy = (f(p + Vector2::new(0.0, h)) - f(p - Vector2::new(0.0, h))) / (2.0 * h);
    Matrix2::from_columns(&[cx, cy])
}

#[test]
fn distortion_jacobian_matches_central_differences() {
    let mut rng = rng("distortion_jacobian_matches_central_differences");
    for (name, d) in lenses() {
        let reach = if name == "fisheye" { 3.0 } else { 0.6 };
        let mut points: Vec<Vector2<f64>> =
            (0..500).map(|_| point_in_disc(&mut rng, reach)).collect();
        // The fisheye map switches formulas at small radii: straddle each switch.
        for r in [0.0, 1e-9, 2e-8, 1e-5, 9e-4, 1.1e-3, 0.3] {
            points.push(Vector2::new(0.6, -0.8) * r);
        }
        for p in points {
            let (value, j) = d.distort_with_jacobian(p);
            assert_eq!(value, d.distort(p), "{name}: value at {p:?}");
            let fd = central_difference(|q| d.distort(q), p);
            let err = (j - fd).norm();
            assert!(
                err <= 1e-7 * (1.0 + j.norm()),
                "{name} at {p:?}: analytic {j:?} vs differences {fd:?}"
            );
        }
    }
}

#[test]
fn pixel_jacobians_match_central_differences() {
    let mut rng = rng("pixel_jacobians_match_central_differences");
    for (name, d) in lenses() {
        let cam = Camera::with_distortion(k(), d).unwrap();
        for _ in 0..200 {
            let p = point_in_disc(&mut rng, 0.6);
            let (px, j) = cam.denormalize_with_jacobian(p);
            assert_eq!(px, cam.denormalize(p));
            let fd = central_difference(|q| cam.denormalize(q), p);
            assert!((j - fd).norm() <= 1e-7 * j.norm(), "{name} at {p:?}");

            let x = Vector3::new(p.x, p.y, 1.0) * rng.range(0.5, 5.0);
            let (px3, j3) = cam.project_with_jacobian(&x);
            assert!((px3 - cam.project(&x)).norm() <= 1e-12 * px3.norm());
            let h = 1e-6 * x.norm();
            for c in 0..3 {
                let mut e = Vector3::zeros();
                e[c] = h;
                let col = (cam.project(&(x + e)) - cam.project(&(x - e))) / (2.0 * h);
                assert!(
                    (j3.column(c) - col).norm() <= 1e-6 * j3.norm(),
                    "{name} at {x:?}, column {c}"
                );
            }
        }
    }
}

#[test]
fn refinement_residual_jacobian_goes_through_the_lens_model() {
    // refine.rs takes the distortion Jacobian from the camera: its residual Jacobian with
    // respect to (δω, δt) matches differences of the residual itself for every lens.
    let mut rng = rng("refinement_residual_jacobian_goes_through_the_lens_model");
    for (name, d) in lenses() {
        let cam = Camera::with_distortion(k(), d).unwrap();
        for _ in 0..50 {
            let pose = facing_pose(&mut rng, 3.0, 60.0, 0.3);
            let x = Vector3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), 0.0);
            let obs = Vector2::new(rng.range(0.0, 640.0), rng.range(0.0, 480.0));
            let (r0, j) = projection_residual(&pose, &x, &obs, Some(&cam)).unwrap();
            let h = 1e-6;
            for c in 0..6 {
                let perturbed = |s: f64| {
                    let mut w = Vector3::zeros();
                    let mut t = pose.t;
                    if c < 3 {
                        w[c] = s;
                    } else {
                        t[c - 3] += s;
                    }
                    let r = pose.r * nalgebra::Rotation3::new(w).matrix();
                    projection_residual(&Pose::new(r, t), &x, &obs, Some(&cam))
                        .unwrap()
                        .0
                };
                let col = (perturbed(h) - perturbed(-h)) / (2.0 * h);
                assert!(
                    (j.column(c) - col).norm() <= 1e-6 * j.norm(),
                    "{name}: column {c} analytic {:?} vs differences {col:?} (residual {r0:?})",
                    j.column(c)
                );
            }
        }
    }
}

/// The forward model reproduces `pd` from the undistorted `p` to a few ulps of `1 + |pd|`.
fn assert_reproduces(d: &Distortion, p: Vector2<f64>, pd: Vector2<f64>, ctx: &str) {
    let r = (d.distort(p) - pd).norm();
    assert!(
        r <= 8.0 * f64::EPSILON * (1.0 + pd.norm()),
        "{ctx}: distort(undistort(pd)) misses pd by {r:.3e}"
    );
}

#[test]
fn undistortion_reproduces_its_input_to_rounding() {
    let mut rng = rng("undistortion_reproduces_its_input_to_rounding");
    for (name, d) in lenses() {
        let reach = if name == "fisheye" { 5.0 } else { 0.7 };
        for i in 0..2000 {
            let p = point_in_disc(&mut rng, reach);
            let pd = d.distort(p);
            let back = d.undistort(pd, i).unwrap();
            assert_reproduces(&d, back, pd, &format!("{name} {i}"));
            assert!(
                (back - p).norm() <= 1e-12 * (1.0 + p.norm()),
                "{name} {i}: {p:?} came back as {back:?}"
            );
        }
    }
}

/// Strong lenses with a fold-over radius inside the field: barrel polynomial, rational with a
/// fold, and a barrel lens with tangential terms.
fn strong_lenses() -> Vec<(&'static str, Distortion)> {
    vec![
        (
            "barrel_k1_k2",
            Distortion::from_slice(&[-0.42, 0.05, 0.0, 0.0]).unwrap(),
        ),
        (
            "rational",
            Distortion::from_slice(&[-0.3, 0.0, 0.0, 0.0, 0.0, 0.4, 0.1, 0.0]).unwrap(),
        ),
        (
            "barrel_tangential",
            Distortion::from_slice(&[-0.42, 0.05, 1e-3, -8e-4, 0.0]).unwrap(),
        ),
        (
            "fisheye_folding",
            Distortion::fisheye([-0.2, 0.01, 0.0, 0.0]).unwrap(),
        ),
    ]
}

#[test]
fn round_trips_near_the_fold_over_radius_of_a_strong_lens() {
    let mut rng = rng("round_trips_near_the_fold_over_radius_of_a_strong_lens");
    for (name, d) in strong_lenses() {
        let fold = d.max_undistorted_radius();
        assert!(fold.is_finite() && fold > 0.3, "{name}: fold radius {fold}");
        // Tangential terms move the fold of the 2D map by ~1e-3: stay clear of that.
        let closest = if name == "barrel_tangential" {
            3e-2
        } else {
            1e-3
        };
        for delta in [1e-1, 3e-2, 1e-2, 3e-3, 1e-3] {
            if delta < closest {
                continue;
            }
            let mut p = Vec::new();
            let mut px = Vec::new();
            for _ in 0..64 {
                let a = rng.range(0.0, std::f64::consts::TAU);
                let q = Vector2::new(a.cos(), a.sin()) * fold * (1.0 - delta);
                p.push(q);
                let pd = d.distort(q);
                px.push([pd.x, pd.y]);
            }
            // Both paths: one point at a time, and the lockstep batch of Camera::normalize_all.
            let cam = Camera::with_distortion(Matrix3::identity(), d).unwrap();
            let mut batch = Vec::new();
            cam.normalize_all(&px, &mut batch).unwrap();
            for (i, q) in p.iter().enumerate() {
                let pd = Vector2::new(px[i][0], px[i][1]);
                let one = d.undistort(pd, i).unwrap();
                // What rounding of the forward model allows: its ulps through the inverse
                // Jacobian (large near the fold, where the radial derivative tends to zero).
                let j_inv = d.distort_with_jacobian(*q).1.try_inverse().unwrap();
                let conditioned = 16.0 * f64::EPSILON * j_inv.norm() * (1.0 + pd.norm());
                for (path, back) in [("undistort", one), ("normalize_all", batch[i])] {
                    let ctx = format!("{name} δ = {delta:e} point {i} ({path})");
                    assert_reproduces(&d, back, pd, &ctx);
                    let err = (back - q).norm();
                    assert!(err <= conditioned, "{ctx}: {q:?} came back as {back:?}");
                    // OpenCV's model: 1e-12 up to 10⁻³ of the fold (the fisheye's tan θ
                    // amplifies θ's rounding by 1 + r², ~40 at its fold here: only the
                    // conditioned bound holds there).
                    if !name.starts_with("fisheye") {
                        assert!(
                            err <= 1e-12 * (1.0 + q.norm()),
                            "{ctx}: {q:?} came back as {back:?}"
                        );
                    }
                }
            }
        }
        // Closer still the inverse is ill-conditioned (the radial derivative tends to zero), but
        // the forward model is still reproduced to rounding.
        for delta in [1e-4, 1e-6, 1e-8] {
            if delta < closest {
                continue;
            }
            let q = Vector2::new(0.6, 0.8) * fold * (1.0 - delta);
            let pd = d.distort(q);
            let back = d.undistort(pd, 0).unwrap();
            assert_reproduces(&d, back, pd, &format!("{name} δ = {delta:e}"));
            assert!(back.norm() < fold);
        }
    }
}

#[test]
fn beyond_the_fold_over_radius_undistortion_fails_or_returns_the_inner_preimage() {
    for (name, d) in strong_lenses() {
        let fold = d.max_undistorted_radius();
        let dir = Vector2::new(0.8, -0.6);
        // The largest distorted radius the lens produces (at the fold, up to tangential terms).
        let peak = d.distort(dir * fold).norm();
        for scale in [1.001, 1.05, 1.5, 3.0] {
            let pd = dir * peak * scale;
            assert_eq!(
                d.undistort(pd, 4),
                Err(Error::UndistortionFailed { index: 4 }),
                "{name}: distorted radius {scale} × the peak"
            );
        }
        // Just past the fold the map comes back down: that distorted point's physical
        // preimage is the one inside the fold, never the one outside.
        let outer = dir * fold * 1.05;
        let pd = d.distort(outer);
        if pd.norm() < peak {
            let back = d.undistort(pd, 0).unwrap();
            assert!(back.norm() < fold, "{name}: {back:?} is beyond the fold");
            assert_reproduces(&d, back, pd, name);
        }
    }
}

/// At and just beyond the largest distorted radius a strong lens produces, where Newton's
/// method stalls against the fold, undistortion either fails (naming the point) or returns a
/// preimage inside the fold that reproduces its input to rounding: a stalled iterate is never a
/// success. Both paths (one point, the lockstep batch), 48 directions, 1e-15 to 1e-3 past the
/// peak of each direction.
#[test]
fn at_the_peak_of_a_strong_lens_a_success_always_reproduces_its_input() {
    let mut failures = 0;
    let mut successes = 0;
    for (name, d) in strong_lenses() {
        let fold = d.max_undistorted_radius();
        let cam = Camera::with_distortion(Matrix3::identity(), d).unwrap();
        let mut px = Vec::new();
        for a in 0..48 {
            let a = a as f64 * std::f64::consts::TAU / 48.0 + 0.1;
            let dir = Vector2::new(a.cos(), a.sin());
            let peak = d.distort(dir * fold).norm();
            for e in [0.0, 1e-15, 1e-13, 1e-11, 1e-9, 1e-7, 1e-5, 1e-3] {
                let pd = dir * peak * (1.0 + e);
                px.push([pd.x, pd.y]);
            }
        }
        for (i, q) in px.iter().enumerate() {
            let pd = Vector2::new(q[0], q[1]);
            let ctx = format!("{name} point {i} at radius {:.17}", pd.norm());
            let one = d.undistort(pd, i);
            // The lockstep path on a chunk of eight copies of the point.
            let mut batch = Vec::new();
            let lanes = cam.normalize_all(&[*q; 8], &mut batch);
            match (one, lanes) {
                (Ok(p), Ok(())) => {
                    successes += 1;
                    assert_reproduces(&d, p, pd, &ctx);
                    assert!(p.norm() < fold, "{ctx}: {p:?} is beyond the fold");
                    for b in &batch {
                        assert_reproduces(&d, *b, pd, &format!("{ctx} (lockstep)"));
                    }
                }
                (Err(Error::UndistortionFailed { index }), Err(e)) => {
                    failures += 1;
                    assert_eq!(index, i, "{ctx}");
                    assert_eq!(e, Error::UndistortionFailed { index: 0 }, "{ctx}");
                }
                (one, lanes) => panic!("{ctx}: one point {one:?}, lockstep {lanes:?}"),
            }
        }
    }
    // Both outcomes occur (tangential terms move the 2D map's peak off the radial one).
    assert!(
        failures > 100 && successes > 50,
        "{failures} failures, {successes} successes"
    );
}

#[test]
fn batch_and_one_point_paths_agree_and_report_the_first_failure() {
    let mut rng = rng("batch_and_one_point_paths_agree_and_report_the_first_failure");
    for (name, d) in lenses().into_iter().chain(strong_lenses()) {
        let cam = Camera::with_distortion(k(), d).unwrap();
        // 8·k + 3 points, so the lockstep chunks and the padded remainder both run.
        let px: Vec<[f64; 2]> = (0..203)
            .map(|_| [rng.range(-100.0, 740.0), rng.range(-100.0, 580.0)])
            .collect();
        let mut batch = Vec::new();
        let all = cam.normalize_all(&px, &mut batch);
        let first_failure =
            (0..px.len()).find(|&i| cam.normalize(Vector2::new(px[i][0], px[i][1]), i).is_err());
        match (all, first_failure) {
            (Ok(()), None) => {
                // The fixed-size path (a marker's corners) gives the same points.
                let four: [[f64; 2]; 4] = [px[0], px[1], px[2], px[3]];
                assert_eq!(
                    cam.normalize_array(&four).unwrap()[..],
                    batch[..4],
                    "{name}"
                );
                let nine: [[f64; 2]; 9] = std::array::from_fn(|i| px[i]);
                assert_eq!(
                    cam.normalize_array(&nine).unwrap()[..],
                    batch[..9],
                    "{name}"
                );
                for (i, p) in px.iter().enumerate() {
                    let one = cam.normalize(Vector2::new(p[0], p[1]), i).unwrap();
                    assert!(
                        (batch[i] - one).norm() <= 4.0 * f64::EPSILON * (1.0 + one.norm()),
                        "{name} {i}: batch {:?} vs one point {one:?}",
                        batch[i]
                    );
                }
            }
            (Err(Error::UndistortionFailed { index }), Some(i)) => {
                assert_eq!(index, i, "{name}")
            }
            (all, first) => panic!("{name}: normalize_all {all:?}, first failing point {first:?}"),
        }
    }
    // The order of errors: a non-finite pixel before an undistortable one is reported first, and
    // the other way round.
    let cam = Camera::with_distortion(k(), strong_lenses()[0].1).unwrap();
    let mut px = vec![[320.0, 240.0]; 11];
    px[6] = [1e6, 240.0];
    px[9] = [f64::NAN, 0.0];
    let mut out = Vec::new();
    assert_eq!(
        cam.normalize_all(&px, &mut out),
        Err(Error::UndistortionFailed { index: 6 })
    );
    let corners: [[f64; 2]; 4] = [px[3], px[4], px[5], px[6]];
    assert_eq!(
        cam.normalize_array(&corners),
        Err(Error::UndistortionFailed { index: 3 })
    );
    px[2] = [0.0, f64::INFINITY];
    assert_eq!(
        cam.normalize_all(&px, &mut out),
        Err(Error::NonFinite {
            what: "image_points",
            index: 2
        })
    );
}

#[test]
fn fisheye_fixed_values() {
    // θ_d = θ·(1 + k1·θ² + …) at p = (1, 0): θ = π/4.
    let t = std::f64::consts::FRAC_PI_4;
    let d = Distortion::fisheye([0.1, 0.0, 0.0, 0.0]).unwrap();
    let pd = d.distort(Vector2::new(1.0, 0.0));
    assert!((pd.x - t * (1.0 + 0.1 * t * t)).abs() < 1e-15 && pd.y == 0.0);
    // All-zero coefficients are the equidistant projection, not the pinhole.
    let equidistant = Distortion::fisheye([0.0; 4]).unwrap();
    assert!(!equidistant.is_zero());
    assert!((equidistant.distort(Vector2::new(0.0, 1.0)).y - t).abs() < 1e-15);
    assert_eq!(equidistant.model(), LensModel::Fisheye([0.0; 4]));
    // Without a fold the one-to-one range ends at 90° off axis; with one, where dθ_d/dθ = 0.
    assert_eq!(equidistant.max_undistorted_radius(), f64::INFINITY);
    let folding = Distortion::fisheye([-0.2, 0.0, 0.0, 0.0]).unwrap();
    let theta_fold = (1.0f64 / 0.6).sqrt();
    assert!((folding.max_undistorted_radius() - theta_fold.tan()).abs() < 1e-9);
    // Distorted radii at or beyond θ_d(90°) have no preimage in front of the camera.
    // (atan(10¹²) = π/2 − 10⁻¹².)
    let edge = equidistant.distort(Vector2::new(1e12, 0.0)).x;
    assert!((edge - (std::f64::consts::FRAC_PI_2 - 1e-12)).abs() < 1e-15);
    assert_eq!(
        equidistant.undistort(Vector2::new(0.0, 1.6), 3),
        Err(Error::UndistortionFailed { index: 3 })
    );
}

/// The fisheye map is the identity near the axis: the principal point itself (where the
/// Newton iteration's `tan θ / |p_d|` would be 0/0) and radii below 1e-8 undistort to
/// themselves.
#[test]
fn fisheye_undistortion_at_the_principal_point_is_the_identity() {
    let d = Distortion::fisheye([0.05, -0.01, 0.003, -0.0005]).unwrap();
    for p in [
        Vector2::zeros(),
        Vector2::new(1e-12, -3e-13),
        Vector2::new(0.0, 5e-9),
    ] {
        assert_eq!(d.undistort(p, 0), Ok(p), "{p:?}");
    }
    let cam = Camera::with_distortion(k(), d).unwrap();
    let centre = cam.normalize(Vector2::new(320.0, 240.0), 0).unwrap();
    assert!(centre.norm() < 1e-15, "{centre:?}");
}

#[test]
fn exact_pose_recovery_through_fisheye_projections() {
    // Wide-angle scenes (targets up to ~70° off axis) projected through the fisheye model: the
    // true pose is a candidate to 1e-9 and reprojects to rounding, as for the pinhole.
    let cam = Camera::fisheye(
        Matrix3::new(291.0, 1.02, 322.5, 0.0, 288.5, 238.25, 0.0, 0.0, 1.0),
        [0.034, -0.0071, 0.0024, -0.00047],
    )
    .unwrap();
    let name = "exact_pose_recovery_through_fisheye_projections";
    let mut rng = rng(name);
    let spec = SceneSpec {
        fov: 2.0,
        embedding: Embedding::Arbitrary,
        either_side: true,
        ..SceneSpec::new(10)
    };
    let mut worst = Worst::default();
    let mut widest = 0.0f64;
    for i in 0..2000 {
        let scene = random_scene(&mut rng, &spec);
        widest = widest.max(max_radius(&scene.pose, &scene.object));
        let px = project_pixels(&scene.pose, &scene.object, &cam);
        let sol = solve(
            ModelPoints::Spatial(&scene.object),
            &px,
            &cam,
            &SolveOptions::default(),
        )
        .unwrap();
        let e = check_exact(
            &sol,
            &scene.pose,
            1e-9,
            1e-9,
            1e-8 * spread(&px),
            &format!("{name} {i}"),
        );
        worst.add(e);
    }
    worst.report(name);
    // The scenes reach well into the fisheye's wide field (atan 2.5 = 68°).
    assert!(widest > 2.5, "widest normalised radius {widest}");
    let side = 0.1;
    let obj = square_object_points(side);
    for i in 0..2000 {
        let depth = rng.range(1.5, 8.0) * side;
        let pose = facing_pose(&mut rng, depth, 70.0, 2.0);
        if min_depth(&pose, &obj) < 0.05 * side {
            continue;
        }
        let px = project_pixels(&pose, &obj, &cam);
        let sol = solve_square(&[px[0], px[1], px[2], px[3]], side, &cam).unwrap();
        check_exact(
            &sol,
            &pose,
            1e-9,
            1e-9,
            1e-8 * spread(&px),
            &format!("{name} square {i}"),
        );
    }
}

#[test]
fn the_specialised_projection_is_the_projection() {
    // Camera::with_projection hands out the lens model's projection for a caller's loop: it
    // must give exactly Camera::project.
    struct Collect<'a>(&'a [Vector3<f64>]);
    impl planarpose::camera::WithProjection for Collect<'_> {
        type Output = Vec<Vector2<f64>>;
        fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> Self::Output {
            self.0.iter().map(project).collect()
        }
    }
    let mut rng = rng("the_specialised_projection_is_the_projection");
    let points: Vec<Vector3<f64>> = (0..100)
        .map(|_| {
            let p = point_in_disc(&mut rng, 0.7);
            Vector3::new(p.x, p.y, 1.0) * rng.range(0.5, 5.0)
        })
        .collect();
    let mut models = lenses();
    models.push(("pinhole", Distortion::default()));
    for (name, d) in models {
        let cam = Camera::with_distortion(k(), d).unwrap();
        let specialised = cam.with_projection(Collect(&points));
        for (x, px) in points.iter().zip(&specialised) {
            assert_eq!(*px, cam.project(x), "{name} at {x:?}");
        }
    }
}
