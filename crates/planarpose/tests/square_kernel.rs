//! The fused square kernel (`solve_square`, `solve_square_normalized`) against the general
//! pipeline (`solve` / `solve_normalized` on the square's four model points): the same two
//! candidates to rounding (1e-12 relative), the same order where the data tell them apart,
//! the same RMS, and the same typed errors on degenerate quads. Seeded from each test's name.

mod common;

use common::*;
use planarpose::{
    solve, solve_normalized, solve_square, solve_square_normalized, square_object_points, Error,
    ModelPoints, Pose, Solution, SolveOptions,
};

/// Rounding-level agreement of two solutions: rotations to 1e-12, translations to 1e-12 of
/// their norm, RMS to 1e-12 of the data's spread (`scale`); the order is compared only where
/// the RMS differ by more than that.
fn assert_same(a: &Solution, b: &Solution, scale: f64, ctx: &str) {
    let swapped = (a.candidates[0].rms - b.candidates[0].rms).abs() > 1e-9 * scale
        && (a.best().rms - a.alternative().rms).abs() <= 1e-9 * scale;
    let b = if swapped {
        [b.candidates[1], b.candidates[0]]
    } else {
        b.candidates
    };
    for (x, y) in a.candidates.iter().zip(&b) {
        let dr = (x.pose.r - y.pose.r).abs().max();
        let dt = (x.pose.t - y.pose.t).norm() / y.pose.t.norm();
        assert!(dr < 1e-12, "{ctx}: rotation differs by {dr:e}");
        assert!(dt < 1e-12, "{ctx}: translation differs by {dt:e}");
        assert!(
            (x.rms - y.rms).abs() <= 1e-12 * scale,
            "{ctx}: rms {} vs {}",
            x.rms,
            y.rms
        );
        assert_eq!(x.in_front, y.in_front, "{ctx}: in_front");
    }
}

fn noisy(p: &[[f64; 2]], rng: &mut planarpose::rng::SplitMix64, sigma: f64) -> Vec<[f64; 2]> {
    p.iter()
        .map(|x| [x[0] + sigma * rng.normal(), x[1] + sigma * rng.normal()])
        .collect()
}

#[test]
fn fused_square_kernel_equals_the_general_pipeline() {
    let mut rng = rng("fused_square_kernel_equals_the_general_pipeline");
    let opts = SolveOptions::default();
    for distorted in [false, true] {
        let cam = camera(distorted);
        for case in 0..4000 {
            let side = [0.05, 1.0, 37.0][case % 3];
            let pose = facing_pose_tilt(&mut rng, 3.0 * side, 2.0, 75.0, 0.35);
            let obj = square_object_points(side);
            let planar: Vec<[f64; 2]> = obj.iter().map(|p| [p[0], p[1]]).collect();
            // Exact and noisy corners (noise in the units of the image: pixels or normalised).
            let sigma = [0.0, 0.3, 2.0][case % 3];
            let px = noisy(&project_pixels(&pose, &obj, &cam), &mut rng, sigma);
            let c = [px[0], px[1], px[2], px[3]];
            let ctx = format!("case {case} distorted {distorted} side {side} sigma {sigma}");
            let fused = solve_square(&c, side, &cam).unwrap();
            let general = solve(ModelPoints::Planar(&planar), &px, &cam, &opts).unwrap();
            assert_same(&fused, &general, spread(&px), &ctx);
            if !distorted {
                let q = noisy(&project_normalized(&pose, &obj), &mut rng, sigma / 800.0);
                let c = [q[0], q[1], q[2], q[3]];
                let fused = solve_square_normalized(&c, side).unwrap();
                let general = solve_normalized(ModelPoints::Planar(&planar), &q, &opts).unwrap();
                assert_same(&fused, &general, spread(&q), &ctx);
            }
        }
    }
}

/// Views within 1e-3 rad of fronto-parallel go through the general pipeline's polish: exact.
#[test]
fn near_fronto_parallel_squares_are_polished_like_the_general_pipeline() {
    let mut rng = rng("near_fronto_parallel_squares_are_polished_like_the_general_pipeline");
    for case in 0..500 {
        let side = 0.2;
        let truth: Pose = facing_pose_tilt(&mut rng, 1.0, 0.0, 0.05, 0.3);
        let obj = square_object_points(side);
        let q = project_normalized(&truth, &obj);
        let sol = solve_square_normalized(&[q[0], q[1], q[2], q[3]], side).unwrap();
        let (dr, dt) = pose_error(&sol.best().pose, &truth);
        assert!(dr < 1e-12 && dt < 1e-12, "case {case}: {dr:e} rad, {dt:e}");
    }
}

/// Degenerate quads: the kernel's typed errors are those of the general square pipeline it
/// replaced (`homography::square` + `ippe::solve_canonical`, checked on that build).
#[test]
fn degenerate_quads_are_refused_with_typed_errors() {
    let cam = camera(false);
    let cases: [([[f64; 2]; 4], Error); 4] = [
        // All corners coincide.
        ([[0.1, 0.2]; 4], Error::DegenerateHomography),
        // Three corners coincide.
        (
            [[0.0, 0.0], [0.1, 0.0], [0.1, 0.0], [0.1, 0.0]],
            Error::DegenerateHomography,
        ),
        // All four collinear.
        (
            [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]],
            Error::DegenerateHomography,
        ),
        // A bow tie whose diagonals are parallel: the centre maps to infinity.
        (
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
            Error::DegenerateHomography,
        ),
    ];
    // Three collinear corners (no area test catches them) and a nearly degenerate square are
    // solved, as before, with finite results: the pinned translations are the old pipeline's.
    let solved: [([[f64; 2]; 4], [f64; 3]); 2] = [
        (
            [[0.0, 0.0], [0.1, 0.0], [0.2, 0.0], [0.1, 0.1]],
            [0.5324954145345164, 0.11641341194628466, 5.360134022581678],
        ),
        (
            [[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1000000001]],
            [0.49999999999999983, 0.49999999999999983, 9.999999994999996],
        ),
    ];
    for (c, t) in solved {
        let s = solve_square_normalized(&c, 1.0).unwrap();
        let dt = (s.best().pose.t - nalgebra::Vector3::from(t)).norm();
        assert!(dt < 1e-12 * s.best().pose.t.norm(), "{c:?}: {dt:e}");
    }
    for (i, (c, want)) in cases.iter().enumerate() {
        assert_eq!(
            solve_square_normalized(c, 1.0).as_ref().err(),
            Some(want),
            "case {i}"
        );
        let px = c.map(|p| [320.0 + 800.0 * p[0], 240.0 + 780.0 * p[1]]);
        assert_eq!(
            solve_square(&px, 1.0, &cam).as_ref().err(),
            Some(want),
            "case {i} in pixels"
        );
    }
}

/// The result does not depend on the model unit: sides from 1e-120 to 1e120 (outside
/// `SIDE_RANGE` and Algorithm 1's unscaled range the kernel takes its general forms, inside
/// them its fast ones: the squared test of J = 0 and `ippe_in_range`) give the rotations and
/// RMS of side 1 to rounding and its translations times the side, and the same refusals, on
/// ordinary, near-fronto-parallel, nearly degenerate and degenerate quads.
#[test]
fn results_do_not_depend_on_the_model_unit() {
    let mut rng = rng("results_do_not_depend_on_the_model_unit");
    let cam = camera(false);
    let sides = [1e-120, 1e-40, 1e-3, 1e3, 1e40, 1e120];
    let obj = square_object_points(1.0);
    let mut refused = 0;
    for case in 0..600 {
        let pose = match case % 3 {
            0 => facing_pose_tilt(&mut rng, 3.0, 0.0, 0.05, 0.3),
            _ => facing_pose_tilt(&mut rng, 3.0, 1.0, 85.0, 0.35),
        };
        let mut c: [[f64; 2]; 4] = {
            let px = project_pixels(&pose, &obj, &cam);
            [px[0], px[1], px[2], px[3]]
        };
        // Corner 3 moved onto (k = 0), or next to (1e-6 px), the line of corners 0 and 2.
        if case % 10 >= 8 {
            let (a, b) = (c[0], c[2]);
            let s = rng.range(0.2, 0.8);
            let off = if case % 10 == 8 { 0.0 } else { 1e-6 };
            c[3] = [a[0] + s * (b[0] - a[0]) + off, a[1] + s * (b[1] - a[1])];
            c[1] = [a[0] + 0.3 * (b[0] - a[0]), a[1] + 0.3 * (b[1] - a[1])];
        }
        let unit = solve_square(&c, 1.0, &cam);
        for side in sides {
            let ctx = format!("case {case} side {side:e}");
            match (&unit, solve_square(&c, side, &cam)) {
                (Ok(a), Ok(b)) => {
                    // Near fronto-parallel only the best candidate is determined to rounding
                    // (the other is polished from a start whose tilt carries ε/ρ).
                    let compared = if case % 3 == 0 { 1 } else { 2 };
                    for (x, y) in a.candidates.iter().zip(&b.candidates).take(compared) {
                        let dr = (x.pose.r - y.pose.r).abs().max();
                        let dt = (x.pose.t * side - y.pose.t).norm() / y.pose.t.norm();
                        assert!(dr < 1e-12, "{ctx}: rotation differs by {dr:e}");
                        assert!(dt < 1e-12, "{ctx}: translation differs by {dt:e}");
                        let drms = (x.rms - y.rms).abs();
                        assert!(drms <= 1e-9 * (1.0 + x.rms), "{ctx}: rms {drms:e}");
                    }
                }
                (Err(a), Err(b)) => assert_eq!(a, &b, "{ctx}"),
                (a, b) => panic!("{ctx}: side 1 {a:?}, side {side:e} {b:?}"),
            }
        }
        refused += unit.is_err() as usize;
    }
    // The exactly collinear quads (one in ten) are refused, the others solved.
    assert_eq!(refused, 60);
}
