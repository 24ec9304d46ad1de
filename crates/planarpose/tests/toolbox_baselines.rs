//! The two baselines as the paper ran them (the RPnP Matlab toolbox) against this project's
//! stronger versions: `epnp` (fixed control points, no Gauss–Newton) vs `epnp_gn`, and `rpp_sp`
//! (≤ 21 orthogonal-iteration steps from a weak-perspective start) vs `rpp_sp_converged`.
//! Exactness where the toolbox is exact, and the behaviour its description predicts: the
//! iteration cap and the unit-dependent control points show up as accuracy lost under noise.

mod common;

use common::*;
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{ModelPoints, Pose};

/// Relative accuracy required of an exact method on noise-free data.
const EXACT: f64 = 1e-8;
/// Focal length (pixels) of the §4.1 simulations, to express pixel noise in normalised units.
const F: f64 = 800.0;

/// A §4.1-like scene: n points uniform on a w-wide square (model units), depth U(f/2, 2f) in the
/// same units, tilt up to 70°, image noise `sigma_px` pixels at f = 800.
struct Scene {
    truth: Pose,
    model: Vec<[f64; 2]>,
    image: Vec<[f64; 2]>,
}

fn scene(rng: &mut SplitMix64, n: usize, w: f64, sigma_px: f64) -> Scene {
    loop {
        let model = uniform_square_points(rng, n, w);
        if !well_spread(&model) {
            continue;
        }
        let depth = rng.range(F / 2.0, 2.0 * F) * w / 300.0;
        let truth = facing_pose(rng, depth, 70.0, 0.3);
        let mut image = project_normalized(&truth, &lift(&model));
        for q in &mut image {
            q[0] += rng.normal() * sigma_px / F;
            q[1] += rng.normal() * sigma_px / F;
        }
        return Scene {
            truth,
            model,
            image,
        };
    }
}

fn best(method: Method, s: &Scene) -> Pose {
    estimate(
        method,
        ModelPoints::Planar(&s.model),
        Observations::Normalized(&s.image),
        &MethodOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{}: {e}", method.info().name))[0]
        .pose
}

/// Mean rotation error (radians) of `method` over `count` seeded scenes.
fn mean_rotation_error(method: Method, test: &str, count: usize, n: usize, sigma_px: f64) -> f64 {
    let mut rng = rng(test);
    let mut sum = 0.0;
    for _ in 0..count {
        let s = scene(&mut rng, n, 300.0, sigma_px);
        sum += best(method, &s).rotation_distance(&s.truth);
    }
    sum / count as f64
}

/// The toolbox's EPnP is exact in exact arithmetic, but it takes the kernel of `M` from the
/// eigenvectors of `MᵀM`, which squares the conditioning, and never polishes: noise-free data
/// give the pose to 1e-6 (w = 1) – 1e-5 (w = 300 model units) at worst, not to rounding (hence
/// `exact: false`). The bound is ~10× the worst measured here.
const TOOLBOX_EPNP_NOISE_FREE: f64 = 1e-4;

#[test]
fn toolbox_epnp_is_exact_up_to_its_conditioning_on_noise_free_scenes() {
    for w in [1.0, 300.0] {
        let mut rng = rng(&format!("toolbox_epnp_is_exact_on_noise_free_scenes/{w}"));
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..1000 {
            let n = [4, 6, 10, 50][k % 4];
            let s = scene(&mut rng, n, w, 0.0);
            let (er, et) = pose_error(&best(Method::Epnp, &s), &s.truth);
            assert!(
                er <= TOOLBOX_EPNP_NOISE_FREE && et <= TOOLBOX_EPNP_NOISE_FREE,
                "w = {w}, scene {k}: {er:.3e} rad, {et:.3e}"
            );
            worst = (worst.0.max(er), worst.1.max(et));
        }
        eprintln!(
            "epnp (toolbox), w = {w}: worst {:.2e} rad, {:.2e}",
            worst.0, worst.1
        );
    }
}

#[test]
fn toolbox_epnp_returns_the_pose_in_front_of_the_camera() {
    // The planar EPnP cannot tell the pose from its point reflection through the camera centre
    // but by the sign of the depth; the toolbox's EPnP_planar.m keeps the one in front. When
    // EPnP's rotation is wrong neither may be (the toolbox then returns nothing; we return the
    // deeper one, flagged not in front).
    let mut rng = rng("toolbox_epnp_returns_the_pose_in_front_of_the_camera");
    let (mut front, cases) = (0, 500);
    for _ in 0..cases {
        let s = scene(&mut rng, 8, 300.0, 1.0);
        let c = estimate(
            Method::Epnp,
            ModelPoints::Planar(&s.model),
            Observations::Normalized(&s.image),
            &MethodOptions::default(),
        )
        .unwrap();
        assert_eq!(c.len(), 1);
        assert!((c[0].pose.r.determinant() - 1.0).abs() < 1e-12);
        let mut mirror = c[0].pose.r;
        for k in 0..3 {
            mirror[(k, 0)] = -mirror[(k, 0)];
            mirror[(k, 1)] = -mirror[(k, 1)];
        }
        let mirrored = Pose::new(mirror, -c[0].pose.t);
        let mirror_in_front = min_depth(&mirrored, &lift(&s.model)) > 0.0;
        assert!(
            c[0].in_front || !mirror_in_front,
            "the mirrored pose was in front"
        );
        front += c[0].in_front as usize;
    }
    assert!(
        front >= cases * 95 / 100,
        "in front in only {front} of {cases}"
    );
}

#[test]
fn toolbox_epnp_depends_on_the_model_unit_and_epnp_gn_does_not() {
    // The same noisy scene in millimetres and in metres: the toolbox's control points sit at
    // one model unit, so its answer changes with the unit; epnp_gn's control points follow the
    // model's spread, so its rotation is the same to rounding.
    let mut rng = rng("toolbox_epnp_depends_on_the_model_unit_and_epnp_gn_does_not");
    let mut changed = 0;
    for _ in 0..200 {
        let mm = scene(&mut rng, 10, 300.0, 2.0);
        let m = Scene {
            truth: Pose::new(mm.truth.r, mm.truth.t / 1000.0),
            model: mm
                .model
                .iter()
                .map(|p| [p[0] / 1000.0, p[1] / 1000.0])
                .collect(),
            image: mm.image.clone(),
        };
        let gn = best(Method::EpnpGn, &mm).rotation_distance(&best(Method::EpnpGn, &m));
        assert!(gn < 1e-9, "epnp_gn changed by {gn:.2e} rad with the unit");
        changed +=
            (best(Method::Epnp, &mm).rotation_distance(&best(Method::Epnp, &m)) > 1e-6) as usize;
    }
    assert!(
        changed > 150,
        "the toolbox EPnP changed with the unit in only {changed} of 200 scenes"
    );
}

#[test]
fn toolbox_epnp_is_less_accurate_than_epnp_gn_under_noise() {
    // §4.1 scenes (w = 300 model units, 1 px noise): Table 11's "EPnP significantly worse".
    let test = "toolbox_epnp_is_less_accurate_than_epnp_gn_under_noise";
    for n in [6, 20] {
        let toolbox = mean_rotation_error(Method::Epnp, test, 1000, n, 1.0);
        let gn = mean_rotation_error(Method::EpnpGn, test, 1000, n, 1.0);
        eprintln!(
            "n = {n}: mean rotation error epnp {:.3}°, epnp_gn {:.3}° (ratio {:.2})",
            toolbox.to_degrees(),
            gn.to_degrees(),
            toolbox / gn
        );
        assert!(toolbox > 1.5 * gn, "n = {n}: {toolbox:.3e} vs {gn:.3e}");
    }
}

#[test]
fn toolbox_rpp_sp_stops_short_of_the_minimum_on_noise_free_scenes() {
    // With exact data the minimum of the object-space error is the truth. Orthogonal iteration
    // converges linearly, so 21 steps get close (the weak-perspective start is good) but, unlike
    // rpp_sp_converged, not to rounding in every scene: the cap is visible.
    let mut rng = rng("toolbox_rpp_sp_stops_short_of_the_minimum_on_noise_free_scenes");
    let (mut short, mut worst_conv, mut errs) = (0, 0.0f64, Vec::new());
    let scenes = 500;
    for _ in 0..scenes {
        let s = scene(&mut rng, 10, 300.0, 0.0);
        let e = best(Method::RppSp, &s).rotation_distance(&s.truth);
        let ec = best(Method::RppSpConverged, &s).rotation_distance(&s.truth);
        errs.push(e);
        short += (e > 1e-6) as usize;
        worst_conv = worst_conv.max(ec);
    }
    errs.sort_by(f64::total_cmp);
    eprintln!(
        "rpp_sp on exact data: {short} of {scenes} scenes > 1e-6 rad off; median {:.2e}, max {:.2e} rad; \
         rpp_sp_converged max {worst_conv:.2e}",
        errs[scenes / 2],
        errs[scenes - 1]
    );
    assert!(worst_conv < EXACT);
    // Measured: 440 of 500 short, median 2.4e-3 rad (0.14°), 90th percentile 9e-2 rad.
    assert!(
        short > scenes * 6 / 10,
        "only {short} of {scenes} scenes stopped short"
    );
    assert!(
        errs[scenes / 2] < 1e-2,
        "median {:.2e} rad",
        errs[scenes / 2]
    );
}

#[test]
fn toolbox_rpp_sp_is_less_accurate_than_rpp_sp_converged_under_noise() {
    // §4.5.1: the paper's RPP-SP has a larger mean rotation error than IPPE+HO; the converged
    // one does not. The cap shows in the mean.
    let test = "toolbox_rpp_sp_is_less_accurate_than_rpp_sp_converged_under_noise";
    let toolbox = mean_rotation_error(Method::RppSp, test, 1000, 20, 3.0);
    let converged = mean_rotation_error(Method::RppSpConverged, test, 1000, 20, 3.0);
    eprintln!(
        "n = 20, 3 px: mean rotation error rpp_sp {:.3}°, rpp_sp_converged {:.3}°",
        toolbox.to_degrees(),
        converged.to_degrees()
    );
    assert!(
        toolbox > 1.05 * converged,
        "{toolbox:.3e} vs {converged:.3e}"
    );
}

#[test]
fn toolbox_rpp_sp_misses_the_second_pose_more_often_than_rpp_sp_converged() {
    // A 4-corner marker 60 sides away, tilted up to 45°: two minima of the object-space error.
    // The second-minimum search runs from the first pose; the toolbox's first pose has had only
    // 21 steps, and from a pose short of its minimum the 1-DoF family may show only one minimum:
    // "if the solution provided by [28] is poor, it is not likely to find a good second
    // solution" (Collins & Bartoli §2.2). The converged variant finds both far more often.
    let mut rng = rng("toolbox_rpp_sp_misses_the_second_pose_more_often_than_rpp_sp_converged");
    let cases = 100;
    let mut both = [0usize; 2];
    let mut worst = [0.0f64; 2];
    for _ in 0..cases {
        let model = vec![[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]];
        let truth = facing_pose(&mut rng, 60.0, 45.0, 0.2);
        let image = project_normalized(&truth, &lift(&model));
        for (k, method) in [Method::RppSp, Method::RppSpConverged]
            .into_iter()
            .enumerate()
        {
            let c = estimate(
                method,
                ModelPoints::Planar(&model),
                Observations::Normalized(&image),
                &MethodOptions::default(),
            )
            .unwrap();
            let nearest = c
                .iter()
                .map(|c| c.pose.rotation_distance(&truth))
                .fold(f64::INFINITY, f64::min);
            worst[k] = worst[k].max(nearest);
            if c.len() == 2 {
                both[k] += 1;
                assert!(c[1].pose.rotation_distance(&c[0].pose) > 1e-6);
            }
        }
    }
    eprintln!(
        "both poses found in {} (rpp_sp) and {} (rpp_sp_converged) of {cases}; nearest to the truth \
         at worst {:.2e} and {:.2e} rad",
        both[0], both[1], worst[0], worst[1]
    );
    assert!(
        both[0] >= 70,
        "rpp_sp found both in only {} of {cases}",
        both[0]
    );
    assert!(both[1] >= 90 && both[1] > both[0] + 10, "{both:?}");
    assert!(
        worst[1] < EXACT,
        "rpp_sp_converged missed the truth by {:.2e} rad",
        worst[1]
    );
}

#[test]
fn both_rpp_sp_variants_report_a_second_minimum_not_a_copy_of_the_first() {
    // Noisy, near-ambiguous views (a 50-wide target 400–1600 away, 2 px): both Necker starts of
    // rpp_sp_converged often descend into one basin; its second candidate must be the other
    // minimum, not that near-copy (which hid the flip in Mode 2 before minima were compared at
    // 1e-4), so in Mode 2 it is at least as good as the toolbox's.
    let mut rng = rng("both_rpp_sp_variants_report_a_second_minimum_not_a_copy_of_the_first");
    let (views, mut copies, mut mode2) = (300, [0usize; 2], [0.0f64; 2]);
    for _ in 0..views {
        // The pose of a §4.1 scene (depth 400–1600), the target shrunk to 50 units wide (E26).
        let mut s = scene(&mut rng, 20, 300.0, 0.0);
        s.model
            .iter_mut()
            .for_each(|p| *p = [p[0] / 6.0, p[1] / 6.0]);
        s.image = project_normalized(&s.truth, &lift(&s.model));
        for q in &mut s.image {
            q[0] += rng.normal() * 2.0 / F;
            q[1] += rng.normal() * 2.0 / F;
        }
        for (k, method) in [Method::RppSp, Method::RppSpConverged]
            .into_iter()
            .enumerate()
        {
            let c = estimate(
                method,
                ModelPoints::Planar(&s.model),
                Observations::Normalized(&s.image),
                &MethodOptions::default(),
            )
            .unwrap();
            if c.len() == 2 && c[0].pose.rotation_distance(&c[1].pose) < 1e-4 {
                copies[k] += 1;
            }
            mode2[k] += c
                .iter()
                .map(|c| c.pose.rotation_distance(&s.truth))
                .fold(f64::INFINITY, f64::min);
        }
    }
    eprintln!(
        "near-copies: rpp_sp {}, rpp_sp_converged {}; Mode 2 mean rotation error {:.3}° and {:.3}°",
        copies[0],
        copies[1],
        (mode2[0] / views as f64).to_degrees(),
        (mode2[1] / views as f64).to_degrees()
    );
    assert_eq!(copies, [0, 0]);
    assert!(mode2[1] <= mode2[0] * 1.10, "{mode2:?}");
}
