//! Hostile inputs (issue 8): configurations built to make a pose solver answer wrongly with a
//! small RMS, or report a non-finite value as success. Each test holds one item of the issue;
//! every random case is seeded from the test name.

// `!(x <= tol)` counts NaN as a failure.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
mod common;

use common::*;
use nalgebra::{Matrix3, Vector3};
use planarpose::methods::{self, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{
    solve_normalized, validate, Error, HomographyMethod, ModelPoints, Pose, SolveOptions,
};

const TOL: f64 = 1e-9;

/// An elongated target: `n` points uniform in an `1 × aspect` rectangle turned by a random
/// in-plane angle, seen by a random pose facing the camera; exact normalised images.
fn elongated_scene(
    rng: &mut SplitMix64,
    n: usize,
    aspect: f64,
) -> (Vec<[f64; 2]>, Pose, Vec<[f64; 2]>) {
    loop {
        let a = rng.range(0.0, std::f64::consts::PI);
        let (c, s) = (a.cos(), a.sin());
        let pts: Vec<[f64; 2]> = (0..n)
            .map(|_| {
                let (x, y) = (rng.range(-0.5, 0.5), rng.range(-0.5, 0.5) * aspect);
                [c * x - s * y, s * x + c * y]
            })
            .collect();
        let depth = rng.range(1.5, 6.0);
        let mut pose = facing_pose_tilt(rng, depth, 0.0, 70.0, 0.35);
        if rng.uniform() < 0.5 {
            pose = flipped(&pose);
        }
        let p3 = lift(&pts);
        if min_depth(&pose, &p3) < 0.05 * depth {
            continue;
        }
        let img = project_normalized(&pose, &p3);
        return (pts, pose, img);
    }
}

fn ill_conditioned(e: &Error) -> bool {
    matches!(
        e,
        Error::IllConditioned { .. } | Error::NotInGeneralPosition { .. }
    )
}

/// Issue 8 item 1: over 10,000 exact scenes with aspect ratios 1:1 to 1:1000 and n = 4..50,
/// every homography estimator and every exact method returns the true pose among its candidates
/// to 1e-9 (rotation angle in rad, ‖Δt‖/‖t‖), or a typed ill-conditioning error.
#[test]
fn elongated_targets_are_exact_or_refused() {
    let mut rng = rng("elongated_targets_are_exact_or_refused");
    let homs = [
        HomographyMethod::HarkerOLeary,
        HomographyMethod::Dlt,
        HomographyMethod::Taubin,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
        HomographyMethod::FourPoint,
    ];
    let exact: Vec<Method> = Method::ALL
        .iter()
        .copied()
        .filter(|m| m.info().exact)
        .collect();
    // name -> (wrong, refused, worst error, where)
    let mut stats: std::collections::BTreeMap<String, (usize, usize, f64, String)> =
        Default::default();
    let scenes = 10_000;
    let mut runs = 0usize;
    for case in 0..scenes {
        let n = 4 + (rng.next_u64() % 47) as usize;
        let aspect = 10f64.powf(-rng.range(0.0, 3.0));
        let (pts, pose, img) = elongated_scene(&mut rng, n, aspect);
        let mut record = |name: String, res: Result<Vec<Pose>, Error>| {
            runs += 1;
            let entry = stats.entry(name.clone()).or_default();
            match res {
                Ok(c) => {
                    let e = c
                        .iter()
                        .map(|p| {
                            let (r, t) = pose_error(p, &pose);
                            r.max(t)
                        })
                        .fold(f64::INFINITY, f64::min);
                    if !(e <= TOL) {
                        entry.0 += 1;
                    }
                    if !(e <= entry.2) {
                        entry.2 = e;
                        entry.3 = format!("case {case} n {n} aspect {aspect:.2e}");
                    }
                }
                Err(e) => {
                    assert!(
                        ill_conditioned(&e),
                        "{name} case {case}: untyped refusal {e}"
                    );
                    entry.1 += 1;
                }
            }
        };
        for h in homs {
            if h == HomographyMethod::FourPoint && n != 4 {
                continue;
            }
            let o = SolveOptions::default().with_homography(h);
            let r = solve_normalized(ModelPoints::Planar(&pts), &img, &o)
                .map(|s| s.candidates.iter().map(|c| c.pose).collect());
            record(format!("solve/{}", h.name()), r);
        }
        for &m in &exact {
            let o = MethodOptions::default().with_seed(case as u64);
            let r = methods::estimate(
                m,
                ModelPoints::Planar(&pts),
                Observations::Normalized(&img),
                &o,
            )
            .map(|c| c.iter().map(|c| c.pose).collect());
            record(format!("method/{}", m.info().name), r);
        }
    }
    let mut refused = 0;
    for (k, v) in &stats {
        eprintln!(
            "{k:24} wrong {:4} refused {:4} worst {:.2e} ({})",
            v.0, v.1, v.2, v.3
        );
        refused += v.1;
        assert_eq!(
            v.0, 0,
            "{k}: {} wrong poses, worst {:.2e} at {}",
            v.0, v.2, v.3
        );
    }
    // Refusals are the exception (four thin points), not the way to pass.
    assert!(refused * 100 < runs, "{refused} refusals in {runs} runs");
}

/// Issue 8 item 1, the reproducer: pixels through the issue's camera. Harker–O'Leary returned
/// 63.8° off with an RMS of 0.08 px.
#[test]
fn harker_oleary_on_the_issue_8_elongated_target() {
    let obj: [[f64; 3]; 5] = [
        [12.5, 0.076, 0.0],
        [-17.44, -0.056, 0.0],
        [1.62, 0.043, 0.0],
        [-6.0, -0.1, 0.0],
        [-5.89, -0.103, 0.0],
    ];
    let k = Matrix3::new(422.57, 0.0, 300.22, 0.0, 450.51, 402.78, 0.0, 0.0, 1.0);
    let cam = planarpose::Camera::new(k, &[]).unwrap();
    let truth = Pose::new(
        planarpose::pose::rvec_to_rotation(&Vector3::new(0.6, 1.0, -0.2)),
        Vector3::new(0.39, 13.22, 210.27),
    );
    let px = project_pixels(&truth, &obj, &cam);
    for h in [
        HomographyMethod::HarkerOLeary,
        HomographyMethod::Dlt,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
    ] {
        let o = SolveOptions::default().with_homography(h);
        let s = planarpose::solve(ModelPoints::Spatial(&obj), &px, &cam, &o).unwrap();
        let (r, t) = pose_error(&s.best().pose, &truth);
        assert!(r < 1e-9 && t < 1e-9, "{h:?}: {r:e} rad, {t:e}");
        assert!(s.best().rms < 1e-9, "{h:?}: rms {} px", s.best().rms);
    }
}

/// The four-point rule (`validate::four_point_error_bound`) is a bound in practice: over
/// thin quadrilaterals (aspect 1:1 to 1:1000) and quadrilaterals with a nearly collinear triple
/// (offset 1 to 1e-6 of the short side), the closed-form pose error of IPPE and of the
/// homography decompositions stays within `FOUR_POINT_BOUND_FACTOR` of it, which is what makes
/// the 1e-10 limit keep unpolished poses exact to 1e-9; every accepted answer (polished above
/// that limit) is exact, and only bounds above `FOUR_POINT_REFUSAL_LIMIT` are refused.
#[test]
fn four_point_error_bound_bounds_the_pose_error() {
    let mut rng = rng("four_point_error_bound_bounds_the_pose_error");
    let (mut worst_ippe, mut worst_hd) = (0.0f64, 0.0f64);
    let mut cases = 0;
    while cases < 4000 {
        let aspect = 10f64.powf(-rng.range(0.0, 3.0));
        let mut pts: Vec<[f64; 2]> = (0..4)
            .map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5) * aspect])
            .collect();
        if cases % 2 == 1 {
            let off = 10f64.powf(-rng.range(0.0, 6.0)) * aspect;
            pts[0] = [-0.5, 0.0];
            pts[1] = [0.5, 0.0];
            pts[2] = [rng.range(-0.4, 0.4), off];
        }
        let a = rng.range(0.0, std::f64::consts::PI);
        let pts: Vec<[f64; 2]> = pts
            .iter()
            .map(|&[x, y]| [a.cos() * x - a.sin() * y, a.sin() * x + a.cos() * y])
            .collect();
        let depth = rng.range(1.5, 6.0);
        let pose = facing_pose_tilt(&mut rng, depth, 0.0, 70.0, 0.35);
        if min_depth(&pose, &lift(&pts)) < 0.05 * depth {
            continue;
        }
        cases += 1;
        let img = project_normalized(&pose, &lift(&pts));
        let [u, q] = [&pts, &img].map(|p| [v2(p[0]), v2(p[1]), v2(p[2]), v2(p[3])]);
        let bound = validate::four_point_error_bound(&u, &q);
        let error = |poses: Vec<Pose>| {
            poses
                .iter()
                .map(|p| {
                    let (r, t) = pose_error(p, &pose);
                    r.max(t)
                })
                .fold(f64::INFINITY, f64::min)
        };
        // Above FOUR_POINT_ERROR_LIMIT, and near fronto-parallel, noise-free candidates are
        // polished: the closed forms' own error is seen below both.
        let rho = pose.r.column(2).cross(&pose.t.normalize()).norm();
        let closed_form = bound <= validate::FOUR_POINT_ERROR_LIMIT
            && rho >= planarpose::ippe::FRONTO_PARALLEL_TILT;
        let o = SolveOptions::default();
        match solve_normalized(ModelPoints::Planar(&pts), &img, &o) {
            Ok(s) => {
                assert!(
                    bound <= validate::FOUR_POINT_REFUSAL_LIMIT,
                    "accepted at {bound:e}"
                );
                let e = error(s.candidates.iter().map(|c| c.pose).collect());
                assert!(e <= TOL, "case {cases}: error {e:e} at bound {bound:e}");
                if closed_form {
                    worst_ippe = worst_ippe.max(e / bound);
                }
            }
            Err(e) => assert!(ill_conditioned(&e), "case {cases}: {e}"),
        }
        for m in [Method::HdZhang, Method::HdSturm] {
            if let Ok(c) = methods::estimate(
                m,
                ModelPoints::Planar(&pts),
                Observations::Normalized(&img),
                &MethodOptions::default(),
            ) {
                let e = error(c.iter().map(|c| c.pose).collect());
                assert!(
                    e <= TOL,
                    "case {cases} {m:?}: error {e:e} at bound {bound:e}"
                );
                if closed_form {
                    worst_hd = worst_hd.max(e / bound);
                }
            }
        }
    }
    eprintln!("pose error / bound: IPPE {worst_ippe:.2}, decompositions {worst_hd:.2}");
    let factor = validate::FOUR_POINT_BOUND_FACTOR;
    assert!(
        worst_ippe <= factor,
        "IPPE: error {worst_ippe:.1} x the bound"
    );
    assert!(
        worst_hd <= factor,
        "decompositions: error {worst_hd:.1} x the bound"
    );
}

/// A fixed tilted pose for the degenerate-configuration checks.
fn tilted_pose() -> Pose {
    Pose::new(
        planarpose::pose::rvec_to_rotation(&Vector3::new(0.4, -0.3, 0.2)),
        Vector3::new(0.1, -0.2, 6.0),
    )
}

/// Solves the exact image of `pts` under `pose` with every homography estimator for n ≥ 5 and
/// returns, per estimator, Ok(pose error) or the error.
fn solve_all(pts: &[[f64; 2]], pose: &Pose) -> Vec<(HomographyMethod, Result<f64, Error>)> {
    let img = project_normalized(pose, &lift(pts));
    [
        HomographyMethod::HarkerOLeary,
        HomographyMethod::Dlt,
        HomographyMethod::Taubin,
        HomographyMethod::MlGaussNewton,
        HomographyMethod::SymmetricTransfer,
    ]
    .into_iter()
    .map(|h| {
        let o = SolveOptions::default().with_homography(h);
        let r = solve_normalized(ModelPoints::Planar(pts), &img, &o).map(|s| {
            s.candidates
                .iter()
                .map(|c| {
                    let (r, t) = pose_error(&c.pose, pose);
                    r.max(t)
                })
                .fold(f64::INFINITY, f64::min)
        });
        (h, r)
    })
    .collect()
}

/// Runs `make(d)` for d = 10⁻¹ … 10⁻¹⁴: every answer is exact (1e-9) or a typed refusal, and
/// once refused at some d the configuration is refused at every smaller d (a monotonic rule).
fn check_offset_sweep(name: &str, make: impl Fn(f64) -> Vec<[f64; 2]>) {
    let pose = tilted_pose();
    let mut refused_at: Option<f64> = None;
    for k in 1..=14 {
        let d = 10f64.powi(-k);
        let pts = make(d);
        let results = solve_all(&pts, &pose);
        let refused = results.iter().filter(|(_, r)| r.is_err()).count();
        for (h, r) in &results {
            match r {
                Ok(e) => assert!(
                    *e <= TOL,
                    "{name} offset {d:e} {h:?}: wrong pose, error {e:e}"
                ),
                Err(e) => assert!(ill_conditioned(e), "{name} offset {d:e} {h:?}: {e}"),
            }
        }
        assert!(
            refused == 0 || refused == results.len(),
            "{name} offset {d:e}: refused by some estimators only: {results:?}"
        );
        if let Some(r) = refused_at {
            assert!(
                refused > 0,
                "{name}: refused at offset {r:e} but solved at {d:e}"
            );
        } else if refused > 0 {
            refused_at = Some(d);
        }
    }
    assert!(refused_at.is_some(), "{name}: never refused");
}

#[test]
fn four_points_three_nearly_collinear() {
    check_offset_sweep("4 points, 3 nearly collinear", |d| {
        vec![[0.0, 0.0], [1.0, d], [2.0, 0.0], [1.0, 1.0]]
    });
}

#[test]
fn nine_nearly_collinear_plus_one() {
    // Nine points within d of a line (alternating sides), one point 0.3 of the spread off it.
    check_offset_sweep("9 nearly collinear + 1", |d| {
        let mut p: Vec<[f64; 2]> = (0..9)
            .map(|i| [i as f64, if i % 3 == 1 { d * 8.0 } else { 0.0 }])
            .collect();
        p.push([4.0, 2.4]);
        p
    });
}

/// The issue's reproducers (issue 8 item 2): exactly degenerate sets are refused as such,
/// whatever the offset of the one point off the line.
#[test]
fn configurations_without_four_points_in_general_position_are_refused() {
    let pose = tilted_pose();
    for off in [1e-3, 1e-1, 1.0] {
        let mut p: Vec<[f64; 2]> = (0..9).map(|i| [i as f64, 0.0]).collect();
        p.push([4.0, off * 8.0]);
        for (h, r) in solve_all(&p, &pose) {
            assert!(
                matches!(r, Err(Error::NotInGeneralPosition { .. })),
                "9 collinear + 1 off by {off}: {h:?} gave {r:?}"
            );
        }
    }
    // 10 points at 3 distinct places, and 4 points at 3 (not "collinear": they are not).
    let three = [[0.0, 0.0], [1.0, 0.0], [0.3, 0.8]];
    for n in [4, 10] {
        let p: Vec<[f64; 2]> = (0..n).map(|i| three[i % 3]).collect();
        for (h, r) in solve_all(&p, &pose) {
            let e = r.expect_err("3 distinct points must be refused");
            assert!(
                matches!(e, Error::NotInGeneralPosition { .. }),
                "{n} points {h:?}: {e}"
            );
            let msg = e.to_string();
            assert!(
                msg.contains("fewer than 4 points in general position"),
                "{msg}"
            );
            assert!(!msg.contains("are collinear:"), "{msg}");
        }
    }
    // The measure: 1-ish for a square, 0 to rounding for the degenerate sets.
    let sq: Vec<nalgebra::Vector2<f64>> = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
        .iter()
        .map(|p| v2(*p))
        .collect();
    let g = planarpose::validate::general_position(&sq);
    assert!((g - 0.6247).abs() < 1e-3, "square: {g}");
}

/// Issue 8 item 3: a non-finite value is never a result. A 1e155 coordinate overflows the
/// weak-perspective RMS, and a 1e186 corner through a 14-coefficient distortion overflows the
/// square's scoring: both are errors that say so.
#[test]
fn non_finite_results_are_errors() {
    let obj = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 1e155]];
    let img = [[0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.1, 0.2], [0.15, 0.3]];
    for m in Method::ALL {
        // A refusal is fine here (its message is held elsewhere); a result must be finite.
        if let Ok(c) = methods::estimate(
            *m,
            ModelPoints::Planar(&obj),
            Observations::Normalized(&img),
            &MethodOptions::default(),
        ) {
            for k in &c {
                assert!(k.rms.is_finite(), "{m:?}: rms {}", k.rms);
            }
        }
    }
    let mut d = [0.0; 14];
    d[0] = -0.2;
    d[4] = 0.01;
    d[13] = 1e-3;
    let k = Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let cam = planarpose::Camera::new(k, &d).unwrap();
    let corners = [
        [300.0, 200.0],
        [400.0, 200.0],
        [400.0, 300.0],
        [1e186, 300.0],
    ];
    match planarpose::solve_square(&corners, 0.1, &cam) {
        Ok(s) => {
            assert!(s.best().rms.is_finite() && s.alternative().rms.is_finite());
            assert!(s.ambiguity().is_finite());
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.contains("collinear"), "{msg}");
        }
    }
    // The finishing check itself, on a candidate with an overflowed RMS.
    let c = planarpose::Candidate {
        pose: Pose::identity(),
        rms: f64::INFINITY,
        in_front: true,
    };
    let e = planarpose::validate::check_finite(&c).unwrap_err();
    assert!(
        e.to_string().contains("beyond the representable scale"),
        "{e}"
    );
    let c = planarpose::Candidate {
        in_front: false,
        ..c
    };
    assert_eq!(
        planarpose::validate::check_finite(&c),
        Err(Error::PointOnCameraPlane)
    );
}

/// Issue 8 item 3: `ambiguity()` is finite everywhere (f64::MAX where the best candidate fits
/// exactly and the other does not, or where the ratio overflows; 1 when both fit exactly), and
/// a refinement whose cost is undefined at its input is an error, not an infinite cost.
#[test]
fn ambiguity_and_refinement_costs_are_finite() {
    let cand = |rms: f64| planarpose::Candidate {
        pose: Pose::identity(),
        rms,
        in_front: true,
    };
    let sol = |a: f64, b: f64| planarpose::Solution {
        candidates: [cand(a), cand(b)],
        plane_deviation: 0.0,
    };
    assert_eq!(sol(0.0, 1e-3).ambiguity(), f64::MAX);
    assert_eq!(sol(1e-300, 1e300).ambiguity(), f64::MAX);
    assert_eq!(sol(0.0, 0.0).ambiguity(), 1.0);
    assert_eq!(sol(0.5, 2.0).ambiguity(), 4.0);
    // A solved exact square: both RMS finite, the ratio finite and ≥ 1.
    let obj = planarpose::square_object_points(0.2);
    let img = project_normalized(&tilted_pose(), &obj);
    let s = planarpose::solve_square_normalized(&[img[0], img[1], img[2], img[3]], 0.2).unwrap();
    assert!(s.ambiguity().is_finite() && s.ambiguity() >= 1.0);
    // The pose puts model point 0 exactly on the camera plane (z = 0).
    let model = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let on_plane = Pose::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 0.0));
    let obs = [[0.1, 0.1], [0.2, 0.1], [0.2, 0.2], [0.1, 0.2]];
    for cost in [
        planarpose::refine::RefineCost::Reprojection,
        planarpose::refine::RefineCost::SymmetricTransfer,
    ] {
        let r = planarpose::refine::refine_pose(
            &on_plane,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs),
            &planarpose::refine::RefineOptions::default().with_cost(cost),
        );
        assert_eq!(r.unwrap_err(), Error::PointOnCameraPlane, "{cost:?}");
    }
}

/// Issue 8 item 4: exactly coplanar elongated points on tilted planes are accepted (the normal
/// from the SVD of the data), and measured boards within 1e-3 of their in-plane spread are
/// accepted with their deviation reported.
#[test]
fn coplanar_elongated_and_measured_boards_are_accepted() {
    let mut rng = rng("coplanar_elongated_and_measured_boards_are_accepted");
    let truth = tilted_pose();
    let mut refused = 0;
    for _ in 0..2000 {
        let aspect = if rng.uniform() < 0.5 { 1e-3 } else { 1e-4 };
        let frame = random_rotation(&mut rng);
        let origin = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let plane: Vec<[f64; 2]> = (0..12)
            .map(|_| [rng.range(-0.5, 0.5), rng.range(-0.5, 0.5) * aspect])
            .collect();
        let obj: Vec<[f64; 3]> = plane
            .iter()
            .map(|p| {
                let x = frame * Vector3::new(p[0], p[1], 0.0) + origin;
                [x.x, x.y, x.z]
            })
            .collect();
        let img = project_normalized(&truth, &lift(&plane));
        let r = solve_normalized(ModelPoints::Spatial(&obj), &img, &SolveOptions::default());
        if let Err(Error::NotPlanar { .. }) = r {
            refused += 1;
        }
    }
    assert_eq!(
        refused, 0,
        "{refused} of 2000 exactly coplanar elongated sets refused"
    );

    // A 20 cm board 2 m from the origin, stored as float32; and a 200 mm board with 0.1 µm of
    // out-of-plane noise.
    let frame = planarpose::pose::rvec_to_rotation(&Vector3::new(0.3, 0.5, -0.2));
    let board: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            [
                (i % 20) as f64 * 0.01 - 0.095,
                (i / 20) as f64 * 0.02 - 0.09,
            ]
        })
        .collect();
    for (origin, noise) in [(Vector3::new(2.0, 0.3, 0.1), 0.0), (Vector3::zeros(), 1e-7)] {
        let obj: Vec<[f64; 3]> = board
            .iter()
            .map(|p| {
                let z = noise * rng.normal();
                let x = frame * Vector3::new(p[0], p[1], z) + origin;
                if noise == 0.0 {
                    [x.x as f32 as f64, x.y as f32 as f64, x.z as f32 as f64]
                } else {
                    [x.x, x.y, x.z]
                }
            })
            .collect();
        let pose = Pose::new(
            truth.r * frame.transpose(),
            truth.t - truth.r * frame.transpose() * origin,
        );
        let img = project_normalized(&pose, &obj);
        let s = solve_normalized(ModelPoints::Spatial(&obj), &img, &SolveOptions::default())
            .unwrap_or_else(|e| panic!("measured board refused: {e}"));
        assert!(
            s.plane_deviation > 0.0 && s.plane_deviation < 1e-4,
            "{}",
            s.plane_deviation
        );
        let est = methods::estimate_detailed(
            Method::Ippe,
            ModelPoints::Spatial(&obj),
            Observations::Normalized(&img),
            &MethodOptions::default(),
        )
        .unwrap();
        assert_eq!(est.plane_deviation, s.plane_deviation);
    }
    // Beyond the tolerance: both numbers are named.
    let mut obj: Vec<[f64; 3]> = board.iter().map(|p| [p[0], p[1], 0.0]).collect();
    obj[7][2] = 0.01;
    let img = project_normalized(&truth, &obj);
    let e =
        solve_normalized(ModelPoints::Spatial(&obj), &img, &SolveOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, Error::NotPlanar { tolerance, .. } if tolerance == 1e-3),
        "{msg}"
    );
    assert!(msg.contains("tolerance 1.0e-3"), "{msg}");
}

/// Issue 8 item 5 (messages): a NaN `u0` is named as such, not as collinear image points; a
/// subnormal square side is an invalid side, not a degenerate image.
#[test]
fn messages_name_the_real_problem() {
    let s = planarpose::square_object_points(1.0);
    let obj: Vec<[f64; 2]> = s.iter().map(|p| [p[0], p[1]]).collect();
    let img = project_normalized(&tilted_pose(), &lift(&obj));
    let o = SolveOptions::default().with_u0(Vector3::new(f64::NAN, 0.0, 0.0));
    let e = solve_normalized(ModelPoints::Planar(&obj), &img, &o).unwrap_err();
    assert_eq!(
        e,
        Error::NonFinite {
            what: "u0",
            index: 0
        }
    );
    assert!(!e.to_string().contains("collinear"), "{e}");
    let corners = [img[0], img[1], img[2], img[3]];
    let e = planarpose::solve_square_normalized(&corners, 1e-320).unwrap_err();
    assert!(matches!(e, Error::InvalidSideLength(_)), "{e}");
    assert!(!e.to_string().contains("collinear"), "{e}");
}
