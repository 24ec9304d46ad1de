//! Noise-free exactness: on synthetic scenes without noise the true pose is one of the two
//! candidates to 1e-9 (rotation angle in radians, ‖Δt‖/‖t‖), it reprojects to rounding, it
//! sorts first whenever the other candidate fits detectably worse, and nothing is NaN.
//!
//! Every configuration runs 10,000 random poses (seeded from the test name) unless stated.
//! Run with `--nocapture` to see the worst errors per configuration.

mod common;

use common::*;
use nalgebra::Vector3;
use planarpose::{
    solve, solve_normalized, solve_square, solve_square_normalized, square_object_points,
    HomographyMethod, ModelPoints, Pose, Solution, SolveOptions,
};

const CASES: usize = 10_000;
const TOL: f64 = 1e-9;
/// Tolerance within 1e-3 rad of fronto-parallel (to the line of sight through the centroid).
/// There the tilt of Eq. 24 is a square root of rounding-sized quantities (it was exact only to
/// ~1e-7, 1e-6 for four points); noise-free candidates are now polished on the data
/// (`ippe::FRONTO_PARALLEL_TILT`), which determine it to rounding.
const FRONTO_ROT_TOL: f64 = 1e-12;
const FRONTO_TRANS_TOL: f64 = 1e-12;
/// The true candidate's RMS, relative to the image spread, must be below this.
const RMS_FLOOR: f64 = 1e-8;
/// The same within 1e-3 rad of fronto-parallel.
const FRONTO_RMS_FLOOR: f64 = 1e-8;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Input {
    /// (N, 2) model points on z = 0, normalised image points.
    Planar,
    /// (N, 3) model points, normalised image points.
    Spatial,
    /// (N, 3) model points, pixels through a camera (with or without distortion).
    Pixels { distorted: bool },
}

fn opts(h: HomographyMethod) -> SolveOptions {
    SolveOptions::default().with_homography(h)
}

/// Solves a scene with the given input kind; returns the solution and the image spread in the
/// units of the RMS.
fn solve_scene(scene: &Scene, input: Input, h: HomographyMethod) -> (Solution, f64) {
    match input {
        Input::Planar => {
            assert!(scene.object.iter().all(|p| p[2] == 0.0));
            let m: Vec<[f64; 2]> = scene.object.iter().map(|p| [p[0], p[1]]).collect();
            let sol = solve_normalized(ModelPoints::Planar(&m), &scene.image, &opts(h)).unwrap();
            (sol, spread(&scene.image))
        }
        Input::Spatial => {
            let sol = solve_normalized(ModelPoints::Spatial(&scene.object), &scene.image, &opts(h))
                .unwrap();
            (sol, spread(&scene.image))
        }
        Input::Pixels { distorted } => {
            let cam = camera(distorted);
            let px = project_pixels(&scene.pose, &scene.object, &cam);
            let sol = solve(ModelPoints::Spatial(&scene.object), &px, &cam, &opts(h)).unwrap();
            (sol, spread(&px))
        }
    }
}

/// Runs `cases` random scenes of `spec` and checks exactness; returns the worst errors.
fn run(
    name: &str,
    cases: usize,
    spec: SceneSpec,
    input: Input,
    h: HomographyMethod,
    rot_tol: f64,
    trans_tol: f64,
) -> Worst {
    let mut rng = rng(name);
    let mut worst = Worst::default();
    let mut worst_rms = 0.0f64;
    for i in 0..cases {
        let mut scene = random_scene(&mut rng, &spec);
        if matches!(input, Input::Pixels { .. }) {
            // Keep the points inside the region where the distortion model is invertible.
            while max_radius(&scene.pose, &scene.object) > 0.7 {
                scene = random_scene(&mut rng, &spec);
            }
        }
        let (sol, s) = solve_scene(&scene, input, h);
        let ctx = format!("{name} case {i}");
        // The reprojection error of a rotation error δ is at most ~δ·spread.
        let floor = RMS_FLOOR.max(10.0 * rot_tol) * s;
        let e = check_exact(&sol, &scene.pose, rot_tol, trans_tol, floor, &ctx);
        worst.add(e);
        worst_rms = worst_rms.max(sol.best().rms / s);
    }
    worst.report(name);
    eprintln!("{name}: worst best-candidate rms / image spread {worst_rms:.2e}");
    worst
}

const HO: HomographyMethod = HomographyMethod::HarkerOLeary;
const DLT: HomographyMethod = HomographyMethod::Dlt;

#[test]
fn random_points_n4() {
    run(
        "random_points_n4_ho",
        CASES,
        SceneSpec::new(4),
        Input::Planar,
        HO,
        TOL,
        TOL,
    );
    run(
        "random_points_n4_dlt",
        CASES,
        SceneSpec::new(4),
        Input::Planar,
        DLT,
        TOL,
        TOL,
    );
}

#[test]
fn random_points_n5() {
    run(
        "random_points_n5_ho",
        CASES,
        SceneSpec::new(5),
        Input::Planar,
        HO,
        TOL,
        TOL,
    );
    run(
        "random_points_n5_dlt",
        CASES,
        SceneSpec::new(5),
        Input::Planar,
        DLT,
        TOL,
        TOL,
    );
}

#[test]
fn random_points_n10() {
    run(
        "random_points_n10_ho",
        CASES,
        SceneSpec::new(10),
        Input::Planar,
        HO,
        TOL,
        TOL,
    );
    run(
        "random_points_n10_dlt",
        CASES,
        SceneSpec::new(10),
        Input::Planar,
        DLT,
        TOL,
        TOL,
    );
}

#[test]
fn random_points_n100() {
    run(
        "random_points_n100_ho",
        CASES,
        SceneSpec::new(100),
        Input::Planar,
        HO,
        TOL,
        TOL,
    );
    run(
        "random_points_n100_dlt",
        CASES,
        SceneSpec::new(100),
        Input::Planar,
        DLT,
        TOL,
        TOL,
    );
}

#[test]
fn random_points_n1000() {
    run(
        "random_points_n1000_ho",
        CASES,
        SceneSpec::new(1000),
        Input::Planar,
        HO,
        TOL,
        TOL,
    );
    run(
        "random_points_n1000_dlt",
        CASES,
        SceneSpec::new(1000),
        Input::Planar,
        DLT,
        TOL,
        TOL,
    );
}

#[test]
fn plane_z0_as_3d_input() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec::new(10);
        run(
            &format!("plane_z0_3d_{tag}"),
            CASES,
            spec,
            Input::Spatial,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn plane_z_const_either_winding() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            embedding: Embedding::ZConst,
            either_side: true,
            ..SceneSpec::new(8)
        };
        run(
            &format!("plane_z_const_{tag}"),
            CASES,
            spec,
            Input::Spatial,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn arbitrary_3d_planes() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            embedding: Embedding::Arbitrary,
            either_side: true,
            ..SceneSpec::new(12)
        };
        run(
            &format!("arbitrary_plane_{tag}"),
            CASES,
            spec,
            Input::Spatial,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn uncentred_model_points() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            embedding: Embedding::Uncentred(100.0),
            ..SceneSpec::new(10)
        };
        run(
            &format!("uncentred_2d_{tag}"),
            CASES,
            spec,
            Input::Planar,
            h,
            TOL,
            TOL,
        );
        run(
            &format!("uncentred_3d_{tag}"),
            CASES,
            spec,
            Input::Spatial,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn distant_near_affine_views() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            depth: (100.0, 1000.0),
            fov: 0.3,
            ..SceneSpec::new(10)
        };
        run(
            &format!("distant_{tag}"),
            CASES,
            spec,
            Input::Planar,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn oblique_views_up_to_89_degrees() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            tilt_deg: (80.0, 89.0),
            depth: (3.0, 8.0),
            ..SceneSpec::new(10)
        };
        run(
            &format!("oblique_{tag}"),
            CASES,
            spec,
            Input::Planar,
            h,
            TOL,
            TOL,
        );
    }
}

#[test]
fn pixels_through_a_camera_with_and_without_distortion() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        for distorted in [false, true] {
            let spec = SceneSpec {
                embedding: Embedding::Arbitrary,
                either_side: true,
                ..SceneSpec::new(10)
            };
            let name = format!("pixels_{tag}_distorted_{distorted}");
            run(&name, CASES, spec, Input::Pixels { distorted }, h, TOL, TOL);
        }
    }
}

/// Square markers: the true pose of a square seen at a random pose.
fn square_case(rng: &mut planarpose::rng::SplitMix64, side: f64) -> (Pose, Vec<[f64; 3]>) {
    let obj = square_object_points(side).to_vec();
    loop {
        let spec = SceneSpec::new(4);
        let depth = rng.range(1.5, 8.0) * side;
        let mut pose = facing_pose_tilt(rng, depth, 0.0, 75.0, spec.fov);
        if rng.uniform() < 0.5 {
            pose = flipped(&pose);
        }
        if min_depth(&pose, &obj) > 0.05 * depth && max_radius(&pose, &obj) < 0.7 {
            return (pose, obj);
        }
    }
}

#[test]
fn square_markers() {
    for side in [0.05, 1.0, 170.0] {
        let name = format!("square_normalized_side_{side}");
        let mut rng = rng(&name);
        let mut worst = Worst::default();
        for i in 0..CASES {
            let (pose, obj) = square_case(&mut rng, side);
            let img = project_normalized(&pose, &obj);
            let c = [img[0], img[1], img[2], img[3]];
            let sol = solve_square_normalized(&c, side).unwrap();
            let e = check_exact(
                &sol,
                &pose,
                TOL,
                TOL,
                RMS_FLOOR * spread(&img),
                &format!("{name} {i}"),
            );
            worst.add(e);
        }
        worst.report(&name);
    }
    for distorted in [false, true] {
        let name = format!("square_pixels_distorted_{distorted}");
        let cam = camera(distorted);
        let mut rng = rng(&name);
        let mut worst = Worst::default();
        for i in 0..CASES {
            let (pose, obj) = square_case(&mut rng, 0.12);
            let px = project_pixels(&pose, &obj, &cam);
            let c = [px[0], px[1], px[2], px[3]];
            let sol = solve_square(&c, 0.12, &cam).unwrap();
            let e = check_exact(
                &sol,
                &pose,
                TOL,
                TOL,
                RMS_FLOOR * spread(&px),
                &format!("{name} {i}"),
            );
            worst.add(e);
        }
        worst.report(&name);
    }
}

/// Symmetric model points (±p pairs, so the centroid is exactly 0) seen fronto-parallel on the
/// optical axis: v = 0 exactly, both candidates coincide.
#[test]
fn fronto_parallel_on_the_optical_axis() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let name = format!("fronto_parallel_v0_{tag}");
        let mut rng = rng(&name);
        let mut worst = Worst::default();
        let mut i = 0;
        while i < CASES {
            let k = 3 + rng.below(8);
            let half = uniform_square_points(&mut rng, k, 1.0);
            if !well_spread(&half) {
                continue;
            }
            i += 1;
            let mut m = Vec::new();
            for p in &half {
                m.push([p[0], p[1]]);
                m.push([-p[0], -p[1]]);
            }
            let spin = rng.range(0.0, 2.0 * std::f64::consts::PI);
            let mut pose = Pose::new(
                axis_angle(&Vector3::z(), spin),
                Vector3::new(0.0, 0.0, rng.range(1.5, 10.0)),
            );
            if i % 2 == 1 {
                pose = flipped(&pose);
            }
            let obj = lift(&m);
            let img = project_normalized(&pose, &obj);
            let sol = solve_normalized(ModelPoints::Planar(&m), &img, &opts(h)).unwrap();
            let ctx = format!("{name} {i}");
            let e = check_exact(
                &sol,
                &pose,
                FRONTO_ROT_TOL,
                FRONTO_TRANS_TOL,
                FRONTO_RMS_FLOOR * spread(&img),
                &ctx,
            );
            worst.add(e);
        }
        worst.report(&name);
    }
}

/// First-order error of the pose that the rounding of the image coordinates alone leaves
/// (rotation in rad, ‖Δt‖/‖t‖): `ε·max|q|·‖rows of (JᵀJ)⁻¹Jᵀ‖_F` with `J` the 2n × 6
/// reprojection Jacobian at the true pose. No method can beat it from the rounded data.
fn rounding_floor(pose: &Pose, object: &[[f64; 3]], image: &[[f64; 2]]) -> (f64, f64) {
    let n = object.len();
    let mut j = nalgebra::DMatrix::<f64>::zeros(2 * n, 6);
    for (i, (x, q)) in object.iter().zip(image).enumerate() {
        let x = Vector3::new(x[0], x[1], x[2]);
        let (_, ji) = planarpose::refine::projection_residual(pose, &x, &v2(*q), None).unwrap();
        j.view_mut((2 * i, 0), (2, 6)).copy_from(&ji);
    }
    let jtj = j.transpose() * &j;
    let m = jtj.try_inverse().unwrap() * j.transpose();
    let qmax = image
        .iter()
        .map(|q| q[0].abs().max(q[1].abs()))
        .fold(0.0, f64::max);
    let e = f64::EPSILON * qmax;
    (
        e * m.rows(0, 3).norm(),
        e * m.rows(3, 3).norm() / pose.t.norm(),
    )
}

/// Issue 8 item 5: exactly fronto-parallel views (tilt 0) and tilts log-uniform in
/// [1e-12, 1e-4] rad, centred on the optical axis and anywhere in the image: four random points
/// and squares (solve_square, normalised and in pixels) are exact to 1e-12.
#[test]
fn fronto_parallel_four_points_and_squares_are_exact_to_1e_12() {
    for (tilt, log_tilt, tag) in [
        ((0.0, 0.0), false, "tilt_0"),
        (
            (1e-12f64.to_degrees(), 1e-4f64.to_degrees()),
            true,
            "log_tilt",
        ),
    ] {
        for fov in [0.0, 0.35] {
            let spec = SceneSpec {
                tilt_deg: tilt,
                log_tilt,
                fov,
                either_side: true,
                ..SceneSpec::new(4)
            };
            let name = format!("fronto_n4_{tag}_fov_{fov}");
            // Exact to 1e-12, or to the data's own rounding floor where that is larger: four
            // rounded image points determine the pose only to ε·κ (seen: a polished pose
            // fitting the data to 4e-17 and 1.6e-12 from the truth, off the optical axis).
            let mut points_rng = rng(&name);
            let mut worst = Worst::default();
            let mut floors = 0;
            for i in 0..CASES {
                let scene = random_scene(&mut points_rng, &spec);
                let m: Vec<[f64; 2]> = scene.object.iter().map(|p| [p[0], p[1]]).collect();
                let sol = match solve_normalized(ModelPoints::Planar(&m), &scene.image, &opts(HO)) {
                    Ok(s) => s,
                    // Random quadrilaterals with three points collinear to 1e-5 (1 in ~10^4).
                    Err(planarpose::Error::NotInGeneralPosition { .. }) => continue,
                    Err(e) => panic!("{name} {i}: {e}"),
                };
                let (fr, ft) = rounding_floor(&scene.pose, &scene.object, &scene.image);
                let (tr, tt) = (1e-12f64.max(10.0 * fr), 1e-12f64.max(10.0 * ft));
                floors += usize::from(tr > 1e-12 || tt > 1e-12);
                let floor = FRONTO_RMS_FLOOR * spread(&scene.image);
                let e = check_exact(&sol, &scene.pose, tr, tt, floor, &format!("{name} {i}"));
                worst.add(e);
            }
            worst.report(&name);
            // The floor, a first-order norm bound, exceeds 1e-12 / 10 for ~1 % of centred views
            // and ~7 % off the axis (small distant targets seen obliquely through the lens).
            eprintln!("{name}: {floors} cases with a rounding floor above 1e-12 / 10");
            assert!(floors * 10 <= CASES, "{name}: {floors} cases above 1e-12");
            // Squares with the same poses, through the analytic square homography.
            let mut rng = rng(&format!("{name}_square"));
            let cam = camera(false);
            let mut worst = Worst::default();
            for i in 0..CASES {
                let scene = random_scene(&mut rng, &spec);
                let side = rng.range(0.2, 1.0);
                let obj = square_object_points(side);
                let img = project_normalized(&scene.pose, &obj);
                let corners = [img[0], img[1], img[2], img[3]];
                let sol = solve_square_normalized(&corners, side).unwrap();
                let floor = FRONTO_RMS_FLOOR * spread(&img);
                let ctx = format!("{name}_square {i}");
                worst.add(check_exact(&sol, &scene.pose, 1e-12, 1e-12, floor, &ctx));
                let px = project_pixels(&scene.pose, &obj, &cam);
                let corners = [px[0], px[1], px[2], px[3]];
                let sol = solve_square(&corners, side, &cam).unwrap();
                let floor = FRONTO_RMS_FLOOR * spread(&px);
                worst.add(check_exact(&sol, &scene.pose, 1e-12, 1e-12, floor, &ctx));
            }
            worst.report(&format!("{name}_square"));
        }
    }
}

/// Within 1e-3 rad of fronto-parallel to the line of sight, anywhere in the image.
#[test]
fn near_fronto_parallel() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let spec = SceneSpec {
            tilt_deg: (0.0, 1e-3f64.to_degrees()),
            either_side: true,
            ..SceneSpec::new(10)
        };
        let name = format!("near_fronto_parallel_{tag}");
        run(
            &name,
            CASES,
            spec,
            Input::Planar,
            h,
            FRONTO_ROT_TOL,
            FRONTO_TRANS_TOL,
        );
        // Fronto-parallel on the optical axis, tilted by up to 1e-3 rad.
        let spec = SceneSpec { fov: 0.0, ..spec };
        run(
            &format!("{name}_on_axis"),
            CASES,
            spec,
            Input::Planar,
            h,
            FRONTO_ROT_TOL,
            FRONTO_TRANS_TOL,
        );
        // Tilts log-uniform in [1e-12, 1e-3] rad, on and off the axis: the small tilts are where
        // the rotation is the square root of rounding-sized quantities.
        for fov in [0.0, 0.35] {
            let spec = SceneSpec {
                tilt_deg: (1e-12f64.to_degrees(), 1e-3f64.to_degrees()),
                log_tilt: true,
                fov,
                ..spec
            };
            let name = format!("{name}_log_tilt_fov_{fov}");
            run(
                &name,
                CASES,
                spec,
                Input::Planar,
                h,
                FRONTO_ROT_TOL,
                FRONTO_TRANS_TOL,
            );
        }
    }
}

/// Object rotations of exactly 180° and within 1e-9 of it.
#[test]
fn rotations_at_and_near_180_degrees() {
    use std::f64::consts::PI;
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        for near in [false, true] {
            let name = format!("rotation_180_{tag}_near_{near}");
            let mut rng = rng(&name);
            let mut worst = Worst::default();
            let mut i = 0;
            while i < CASES {
                // Axis near z (plane normal away from the camera) or in the plane (toward it).
                let a = random_unit(&mut rng);
                let az2 = a.z * a.z;
                if (0.25..=0.75).contains(&az2) {
                    continue;
                }
                let angle = if near { PI - rng.range(0.0, 1e-9) } else { PI };
                let r = axis_angle(&a, angle);
                let m = uniform_square_points(&mut rng, 10, 1.0);
                let t = Vector3::new(
                    rng.range(-0.5, 0.5),
                    rng.range(-0.5, 0.5),
                    rng.range(2.0, 6.0),
                );
                let pose = Pose::new(r, t);
                let obj = lift(&m);
                if !well_spread(&m) || min_depth(&pose, &obj) < 0.2 {
                    continue;
                }
                assert!((pose.rvec().norm() - angle).abs() < 1e-6);
                let img = project_normalized(&pose, &obj);
                let sol = solve_normalized(ModelPoints::Planar(&m), &img, &opts(h)).unwrap();
                let e = check_exact(
                    &sol,
                    &pose,
                    TOL,
                    TOL,
                    RMS_FLOOR * spread(&img),
                    &format!("{name} {i}"),
                );
                worst.add(e);
                i += 1;
            }
            worst.report(&name);
        }
    }
}

/// The same scene in mm, m and km: the same rotations, translations equal up to the unit.
#[test]
fn targets_in_mm_m_and_km() {
    for (h, tag) in [(HO, "ho"), (DLT, "dlt")] {
        let name = format!("units_{tag}");
        let mut rng = rng(&name);
        let mut worst = Worst::default();
        let mut worst_units = Worst::default();
        let spec = SceneSpec {
            embedding: Embedding::Arbitrary,
            either_side: true,
            ..SceneSpec::new(10)
        };
        for i in 0..CASES {
            let scene = random_scene(&mut rng, &spec);
            let mut sols = Vec::new();
            for unit in [1e3, 1.0, 1e-3] {
                let obj: Vec<[f64; 3]> = scene
                    .object
                    .iter()
                    .map(|p| [p[0] * unit, p[1] * unit, p[2] * unit])
                    .collect();
                let truth = Pose::new(scene.pose.r, scene.pose.t * unit);
                let sol =
                    solve_normalized(ModelPoints::Spatial(&obj), &scene.image, &opts(h)).unwrap();
                let ctx = format!("{name} {i} unit {unit}");
                worst.add(check_exact(
                    &sol,
                    &truth,
                    TOL,
                    TOL,
                    RMS_FLOOR * spread(&scene.image),
                    &ctx,
                ));
                sols.push((sol, unit));
            }
            // Equal up to the unit: compare the best candidates of mm and km with the metre one.
            let (m_sol, _) = &sols[1];
            for (sol, unit) in [&sols[0], &sols[2]] {
                for (a, b) in sol.candidates.iter().zip(&m_sol.candidates) {
                    let scaled = Pose::new(a.pose.r, a.pose.t / *unit);
                    let e = pose_error(&scaled, &b.pose);
                    assert!(
                        e.0 < TOL && e.1 < TOL,
                        "{name} {i}: unit {unit} differs: {e:?}"
                    );
                    worst_units.add(e);
                }
            }
        }
        worst.report(&name);
        worst_units.report(&format!("{name} (mm and km against m)"));
    }
}

/// A fronto-parallel square centred on the optical axis, exactly: v = 0, J a scaled rotation.
#[test]
fn square_fronto_parallel_exact() {
    let name = "square_fronto_parallel_exact";
    let mut rng = rng(name);
    for i in 0..CASES {
        let spin = rng.range(0.0, 2.0 * std::f64::consts::PI);
        let mut pose = Pose::new(
            axis_angle(&Vector3::z(), spin),
            Vector3::new(0.0, 0.0, rng.range(0.5, 5.0)),
        );
        if i % 2 == 1 {
            pose = flipped(&pose);
        }
        let obj = square_object_points(0.2).to_vec();
        let img = project_normalized(&pose, &obj);
        let c = [img[0], img[1], img[2], img[3]];
        let sol = solve_square_normalized(&c, 0.2).unwrap();
        let e = check_exact(
            &sol,
            &pose,
            FRONTO_ROT_TOL,
            FRONTO_TRANS_TOL,
            FRONTO_RMS_FLOOR * spread(&img),
            &format!("{name} {i}"),
        );
        assert!(e.0 < FRONTO_ROT_TOL);
        // Both candidates are the same pose.
        let d = sol.candidates[0]
            .pose
            .rotation_distance(&sol.candidates[1].pose);
        assert!(
            d < 2.0 * FRONTO_ROT_TOL,
            "{name} {i}: candidates differ by {d}"
        );
    }
}
