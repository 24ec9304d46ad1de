//! The four-lane square kernel (`solve_square_batch`) against the single call
//! (`solve_square`), marker by marker: the same bits for every value of a solved marker and the
//! same typed error for a refused one, on mixed batches (ordinary, near-fronto-parallel,
//! degenerate, non-finite and behind-camera markers) whose lengths are not multiples of four,
//! through pinhole, 5- and 8-coefficient, tilted and fisheye cameras. Seeded from each test's
//! name.

mod common;

use common::*;
use planarpose::rng::SplitMix64;
use planarpose::{
    solve_square, solve_square_batch, square_object_points, Camera, Error, Result, Solution,
};

/// Bit equality of two results (NaN-safe, signed zeros told apart).
fn assert_bits(batch: &Result<Solution>, single: &Result<Solution>, ctx: &str) {
    match (batch, single) {
        (Ok(a), Ok(b)) => {
            for (x, y) in a.candidates.iter().zip(&b.candidates) {
                for (u, v) in x.pose.r.iter().zip(y.pose.r.iter()) {
                    assert_eq!(u.to_bits(), v.to_bits(), "{ctx}: R {u:e} vs {v:e}");
                }
                for (u, v) in x.pose.t.iter().zip(y.pose.t.iter()) {
                    assert_eq!(u.to_bits(), v.to_bits(), "{ctx}: t {u:e} vs {v:e}");
                }
                assert_eq!(x.rms.to_bits(), y.rms.to_bits(), "{ctx}: rms");
                assert_eq!(x.in_front, y.in_front, "{ctx}: in_front");
            }
            assert_eq!(a.plane_deviation.to_bits(), b.plane_deviation.to_bits());
        }
        // Debug text: an error holding a NaN side is not equal to itself.
        (Err(a), Err(b)) => assert_eq!(format!("{a:?}"), format!("{b:?}"), "{ctx}: error"),
        _ => panic!("{ctx}: batch {batch:?} vs single {single:?}"),
    }
}

/// One marker of a mixed batch: mostly ordinary views, with every kind the lanes hand back.
fn marker(rng: &mut SplitMix64, side: f64, cam: &Camera) -> [[f64; 2]; 4] {
    let obj = square_object_points(side);
    let kind = rng.below(20);
    let pose = match kind {
        // Within 1e-3 rad of fronto-parallel (the scalar kernel's polish) and just outside.
        0 => facing_pose_tilt(rng, 3.0 * side, 0.0, 0.05, 0.3),
        1 => facing_pose_tilt(rng, 3.0 * side, 0.05, 0.1, 0.3),
        _ => facing_pose_tilt(rng, 3.0 * side, 1.0, 80.0, 0.35),
    };
    let px = project_pixels(&pose, &obj, cam);
    let mut c = [px[0], px[1], px[2], px[3]];
    let sigma = [0.0, 0.3, 2.0][rng.below(3)];
    for p in &mut c {
        p[0] += sigma * rng.normal();
        p[1] += sigma * rng.normal();
    }
    match kind {
        // Degenerate quads: a repeated corner, collinear corners, all corners equal.
        2 => c[2] = c[1],
        3 => {
            c[2] = [2.0 * c[1][0] - c[0][0], 2.0 * c[1][1] - c[0][1]];
            c[3] = [3.0 * c[1][0] - 2.0 * c[0][0], 3.0 * c[1][1] - 2.0 * c[0][1]];
        }
        4 => c = [c[0]; 4],
        // Non-finite corners.
        5 => {
            c[rng.below(4)][rng.below(2)] = [f64::NAN, f64::INFINITY, -f64::INFINITY][rng.below(3)]
        }
        // Reversed winding (the mirrored square), and a self-crossing quad whose homography
        // puts the horizon through the square: corners behind the camera (in_front false).
        6 => c.reverse(),
        7 => c.swap(0, 1),
        // Huge and tiny pixel coordinates.
        8 => c = c.map(|p| [p[0] * 1e200, p[1] * 1e200]),
        9 => c = c.map(|p| [p[0] * 1e-300, p[1] * 1e-300]),
        _ => {}
    }
    c
}

fn cameras() -> Vec<(&'static str, Camera)> {
    let k = planarpose::nalgebra::Matrix3::new(800.0, 0.0, 320.0, 0.0, 780.0, 240.0, 0.0, 0.0, 1.0);
    let skewed =
        planarpose::nalgebra::Matrix3::new(900.0, 2.5, 300.0, 0.0, 880.0, 250.0, 0.0, 0.0, 1.0);
    vec![
        ("pinhole", camera(false)),
        ("pinhole skewed", Camera::new(skewed, &[]).unwrap()),
        ("k5", camera(true)),
        (
            "k8",
            Camera::new(k, &[-0.3, 0.1, 1e-3, -5e-4, -0.02, 0.05, 0.01, 0.002]).unwrap(),
        ),
        (
            "k14 tilted",
            Camera::new(
                k,
                &[
                    -0.2, 0.04, 1e-3, 5e-4, 0.0, 0.0, 0.0, 0.0, 1e-3, -2e-4, 5e-4, 1e-4, 0.01,
                    -0.02,
                ],
            )
            .unwrap(),
        ),
        (
            "fisheye",
            Camera::fisheye(k, [0.05, -0.01, 0.002, -3e-4]).unwrap(),
        ),
    ]
}

#[test]
fn batch_equals_single_calls_bit_for_bit() {
    let mut rng = rng("batch_equals_single_calls_bit_for_bit");
    let (mut solved, mut behind) = (0, 0);
    for (name, cam) in cameras() {
        for (b, side) in [0.05, 1.0, 37.0].into_iter().enumerate() {
            // Lengths around the lane count and the undistortion block.
            for m in [0, 1, 2, 3, 5, 7, 64, 65, 130, 1001] {
                let corners: Vec<_> = (0..m).map(|_| marker(&mut rng, side, &cam)).collect();
                let mut out = vec![Err(Error::CoincidentPoints); m];
                solve_square_batch(&corners, side, &cam, &mut out);
                for (i, (c, r)) in corners.iter().zip(&out).enumerate() {
                    let single = solve_square(c, side, &cam);
                    solved += single.is_ok() as usize;
                    behind += single
                        .as_ref()
                        .is_ok_and(|s| s.candidates.iter().any(|c| !c.in_front))
                        as usize;
                    assert_bits(
                        r,
                        &single,
                        &format!("{name} side#{b} m {m} marker {i}: {c:?}"),
                    );
                }
            }
        }
    }
    // Most markers are ordinary views: the lanes, not only the fallback, were compared.
    assert!(solved > 10_000, "{solved} solved markers");
    assert!(
        behind > 100,
        "{behind} markers with corners behind the camera"
    );
}

/// A side the scalar kernel refuses fails every marker with its error.
#[test]
fn bad_sides_fail_every_marker_like_the_single_call() {
    let mut rng = rng("bad_sides_fail_every_marker_like_the_single_call");
    let cam = camera(false);
    let corners: Vec<_> = (0..9).map(|_| marker(&mut rng, 1.0, &cam)).collect();
    for side in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-320] {
        let mut out = vec![Err(Error::CoincidentPoints); corners.len()];
        solve_square_batch(&corners, side, &cam, &mut out);
        for (c, r) in corners.iter().zip(&out) {
            let single = solve_square(c, side, &cam);
            assert!(single.is_err());
            assert_bits(r, &single, &format!("side {side}"));
        }
    }
}
