//! The PnP baselines: EPnP, RPnP, RPP-SP, P3P and the §4.6 virtual-correspondence
//! strategies. Exactness on noise-free scenes, the P3P solver alone, typed errors on degenerate
//! input, and no panics on arbitrary input.

mod common;

use common::*;
use nalgebra::{Matrix3, Vector3};
use planarpose::methods::p3p::p3p;
use planarpose::methods::{estimate, Method, MethodOptions};
use planarpose::reprojection::Observations;
use planarpose::rng::SplitMix64;
use planarpose::{Error, ModelPoints, Pose};
use proptest::prelude::*;

/// The methods of this part.
const FAMILY_B: [Method; 8] = [
    Method::Epnp,
    Method::EpnpGn,
    Method::Rpnp,
    Method::RppSp,
    Method::RppSpConverged,
    Method::P3pRandom,
    Method::P3pRegular,
    Method::RpnpVirtual,
];

/// Relative accuracy required of an exact method on noise-free data.
const EXACT: f64 = 1e-8;

#[derive(Clone, Copy, Debug)]
enum Layout {
    /// n points uniform in a w × w square.
    Uniform,
    /// Four on the corners (±w/2, ±w/2), the rest uniform (Collins & Bartoli §4.5.2).
    Corners,
}

struct Scene {
    truth: Pose,
    model: Vec<[f64; 2]>,
    image: Vec<[f64; 2]>,
}

/// A noise-free scene: a w × w square (w random in [0.2, 5], offset from the object origin by up
/// to w/2) seen from 2–10 w away, tilted up to 70°, within ±0.3 of the optical axis. For n = 4
/// every triangle of the points has area ≥ 1 % of w².
fn scene(rng: &mut SplitMix64, n: usize, layout: Layout) -> Scene {
    let w = rng.range(0.2, 5.0);
    let mut model = uniform_square_points(rng, n, w);
    // Four points three of which nearly coincide or align make the homography (hence IPPE and
    // the homography-based methods) ill-conditioned far beyond rounding: redraw them.
    while n == 4 && min_triangle_area(&model) < 0.01 * w * w {
        model = uniform_square_points(rng, n, w);
    }
    if let Layout::Corners = layout {
        let h = w / 2.0;
        for (i, c) in [[h, h], [h, -h], [-h, -h], [-h, h]].into_iter().enumerate() {
            model[i] = c;
        }
    }
    let off = [rng.range(-w / 2.0, w / 2.0), rng.range(-w / 2.0, w / 2.0)];
    for p in &mut model {
        p[0] += off[0];
        p[1] += off[1];
    }
    let depth = w * rng.range(2.0, 10.0);
    let truth = facing_pose(rng, depth, 70.0, 0.3);
    let image = project_normalized(&truth, &lift(&model));
    Scene {
        truth,
        model,
        image,
    }
}

fn min_triangle_area(p: &[[f64; 2]]) -> f64 {
    let mut m = f64::INFINITY;
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            for k in j + 1..p.len() {
                let (a, b) = (
                    [p[j][0] - p[i][0], p[j][1] - p[i][1]],
                    [p[k][0] - p[i][0], p[k][1] - p[i][1]],
                );
                m = m.min(0.5 * (a[0] * b[1] - a[1] * b[0]).abs());
            }
        }
    }
    m
}

/// Largest (rotation, translation) error of the candidate nearest the truth over all scenes,
/// and how often the nearest candidate was not the best-scored one.
struct Accuracy {
    worst_rot: f64,
    worst_t: f64,
    not_first: usize,
    scenes: usize,
    /// Scenes where no candidate was within `EXACT` of the truth.
    failures: usize,
}

fn accuracy(method: Method, test: &str, per_config: usize) -> Accuracy {
    let mut acc = Accuracy {
        worst_rot: 0.0,
        worst_t: 0.0,
        not_first: 0,
        scenes: 0,
        failures: 0,
    };
    for n in [4, 6, 10, 50] {
        for layout in [Layout::Uniform, Layout::Corners] {
            let name = format!("{test}/{n}/{layout:?}");
            let mut rng = rng(&name);
            for k in 0..per_config {
                let s = scene(&mut rng, n, layout);
                let opts = MethodOptions::default().with_seed(k as u64);
                let cands = estimate(
                    method,
                    ModelPoints::Planar(&s.model),
                    Observations::Normalized(&s.image),
                    &opts,
                )
                .unwrap_or_else(|e| panic!("{name} scene {k}: {e}"));
                let (idx, (er, et)) = cands
                    .iter()
                    .map(|c| pose_error(&c.pose, &s.truth))
                    .enumerate()
                    .min_by(|a, b| (a.1 .0 + a.1 .1).total_cmp(&(b.1 .0 + b.1 .1)))
                    .expect("estimate never returns an empty success");
                if !(er <= EXACT && et <= EXACT) {
                    eprintln!(
                        "{:?} {name} scene {k}: rotation error {er:.3e} rad, translation {et:.3e}",
                        method
                    );
                    acc.failures += 1;
                } else {
                    acc.worst_rot = acc.worst_rot.max(er);
                    acc.worst_t = acc.worst_t.max(et);
                    acc.not_first += (idx != 0) as usize;
                }
                acc.scenes += 1;
            }
        }
    }
    eprintln!(
        "{:<13} {} scenes, {} not exact; of the others worst rotation {:.2e} rad, \
         worst ‖Δt‖/‖t‖ {:.2e}, truth not first {}×",
        method.info().name,
        acc.scenes,
        acc.failures,
        acc.worst_rot,
        acc.worst_t,
        acc.not_first
    );
    acc
}

/// 8 configurations × 130 = 1040 scenes per method.
const PER_CONFIG: usize = 130;

#[test]
fn epnp_is_exact_on_noise_free_scenes() {
    // epnp_gn: the toolbox's `epnp` is not exact to rounding (tests/toolbox_baselines.rs).
    let a = accuracy(
        Method::EpnpGn,
        "epnp_is_exact_on_noise_free_scenes",
        PER_CONFIG,
    );
    assert_eq!((a.failures, a.not_first), (0, 0));
}

#[test]
fn rpnp_is_exact_on_noise_free_scenes() {
    let a = accuracy(
        Method::Rpnp,
        "rpnp_is_exact_on_noise_free_scenes",
        PER_CONFIG,
    );
    assert_eq!((a.failures, a.not_first), (0, 0));
}

/// RPP-SP is a local method (`exact: false`): exact whenever it reaches the truth's basin, which
/// it fails to do in 1 of these 1040 scenes (a spurious minimum of the object-space error). The
/// bound below is that measured rate, so a regression in the starts or the descent shows up.
#[test]
fn rpp_sp_is_exact_when_it_reaches_the_global_minimum() {
    // rpp_sp_converged; the toolbox's capped `rpp_sp` is in tests/toolbox_baselines.rs.
    let a = accuracy(
        Method::RppSpConverged,
        "rpp_sp_is_exact_on_noise_free_scenes",
        PER_CONFIG,
    );
    assert!(
        a.failures <= 1,
        "{} of {} scenes missed",
        a.failures,
        a.scenes
    );
    assert_eq!(a.not_first, 0);
}

#[test]
fn p3p_random_has_the_truth_among_its_candidates() {
    let a = accuracy(
        Method::P3pRandom,
        "p3p_random_has_the_truth_among_its_candidates",
        PER_CONFIG,
    );
    assert_eq!(a.failures, 0);
}

#[test]
fn p3p_regular_has_the_truth_among_its_candidates() {
    let a = accuracy(
        Method::P3pRegular,
        "p3p_regular_has_the_truth_among_its_candidates",
        PER_CONFIG,
    );
    assert_eq!(a.failures, 0);
}

#[test]
fn rpnp_virtual_is_exact_on_noise_free_scenes() {
    let a = accuracy(
        Method::RpnpVirtual,
        "rpnp_virtual_is_exact_on_noise_free_scenes",
        PER_CONFIG,
    );
    assert_eq!(a.failures, 0);
}

#[test]
fn p3p_finds_the_truth_for_random_triangles() {
    let mut rng = rng("p3p_finds_the_truth_for_random_triangles");
    let (mut worst_r, mut worst_t, mut cases, mut counts) = (0.0f64, 0.0f64, 0, [0usize; 5]);
    while cases < 2000 {
        let tri: [Vector3<f64>; 3] = std::array::from_fn(|_| {
            Vector3::new(
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            )
        });
        // Non-degenerate: area at least 5 % of the squared longest side.
        let longest = (0..3)
            .map(|i| (tri[i] - tri[(i + 1) % 3]).norm_squared())
            .fold(0.0, f64::max);
        if (tri[1] - tri[0]).cross(&(tri[2] - tri[0])).norm() < 0.1 * longest {
            continue;
        }
        let r = random_rotation(&mut rng);
        let t = Vector3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(3.0, 10.0),
        );
        let truth = Pose::new(r, t);
        // Bearings of any length.
        let rays = tri.map(|x| truth.transform(&x) * rng.range(0.1, 10.0));
        let sols = p3p(tri, rays);
        assert!(sols.len() <= 4);
        counts[sols.len()] += 1;
        let (er, et) = sols
            .iter()
            .map(|s| pose_error(s, &truth))
            .min_by(|a, b| (a.0 + a.1).total_cmp(&(b.0 + b.1)))
            .unwrap_or_else(|| panic!("case {cases}: no solution"));
        assert!(
            er <= EXACT && et <= EXACT,
            "case {cases}: {er:.3e} rad, {et:.3e}"
        );
        for s in &sols {
            assert!((s.r.transpose() * s.r - Matrix3::identity()).norm() < 1e-12);
            assert!((s.r.determinant() - 1.0).abs() < 1e-12);
        }
        worst_r = worst_r.max(er);
        worst_t = worst_t.max(et);
        cases += 1;
    }
    eprintln!(
        "p3p: {cases} triangles, worst rotation {worst_r:.2e} rad, worst ‖Δt‖/‖t‖ {worst_t:.2e}, \
         solution counts 1..4: {:?}",
        &counts[1..]
    );
}

#[test]
fn p3p_random_is_reproducible_from_its_seed() {
    let mut rng = rng("p3p_random_is_reproducible_from_its_seed");
    let s = scene(&mut rng, 10, Layout::Uniform);
    let run = |seed| {
        estimate(
            Method::P3pRandom,
            ModelPoints::Planar(&s.model),
            Observations::Normalized(&s.image),
            &MethodOptions::default().with_seed(seed),
        )
        .unwrap()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn rpp_sp_returns_both_poses_of_an_ambiguous_view() {
    // A 4-corner marker 60 sides away, tilted up to 45°: weak perspective, so the object-space
    // error has the two minima of the flip ambiguity and RPP-SP must report both, truth first.
    let mut rng = rng("rpp_sp_returns_both_poses_of_an_ambiguous_view");
    let (mut both, cases) = (0, 100);
    for _ in 0..cases {
        let model = vec![[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5]];
        let truth = facing_pose(&mut rng, 60.0, 45.0, 0.2);
        let image = project_normalized(&truth, &lift(&model));
        let c = estimate(
            Method::RppSpConverged,
            ModelPoints::Planar(&model),
            Observations::Normalized(&image),
            &MethodOptions::default(),
        )
        .unwrap();
        let (er, et) = pose_error(&c[0].pose, &truth);
        assert!(er <= EXACT && et <= EXACT, "{er:.3e} {et:.3e}");
        if c.len() == 2 {
            both += 1;
            assert!(c[1].rms > c[0].rms);
            assert!(c[1].pose.rotation_distance(&c[0].pose) > 1e-6);
        }
    }
    eprintln!("rpp_sp: second pose found in {both} of {cases} ambiguous views");
    assert!(
        both >= 90,
        "second pose found in only {both} of {cases} ambiguous views"
    );
}

#[test]
fn degenerate_inputs_give_typed_errors() {
    let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.4, 0.7]];
    let image = [[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1], [0.04, 0.07]];
    let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]];
    let same = [[1.0, 2.0]; 5];
    let image_line = [[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.15, 0.15]];
    let mut nan_model = square;
    nan_model[2][1] = f64::NAN;
    let mut inf_image = image;
    inf_image[3][0] = f64::INFINITY;
    let opts = MethodOptions::default();
    for m in FAMILY_B {
        let run = |model: &[[f64; 2]], img: &[[f64; 2]]| {
            estimate(
                m,
                ModelPoints::Planar(model),
                Observations::Normalized(img),
                &opts,
            )
        };
        assert!(run(&square, &image).is_ok(), "{m:?} on a valid problem");
        assert_eq!(run(&line, &image), Err(Error::CollinearPoints), "{m:?}");
        assert_eq!(run(&same, &image), Err(Error::CoincidentPoints), "{m:?}");
        assert_eq!(
            run(&nan_model, &image),
            Err(Error::NonFinite {
                what: "object_points",
                index: 2
            }),
            "{m:?}"
        );
        assert_eq!(
            run(&square, &inf_image),
            Err(Error::NonFinite {
                what: "image_points",
                index: 3
            }),
            "{m:?}"
        );
        assert_eq!(
            run(&square[..3], &image[..3]),
            Err(Error::TooFewPoints { needed: 4, got: 3 }),
            "{m:?}"
        );
        assert_eq!(
            run(&square, &image[..4]),
            Err(Error::CountMismatch {
                object: 5,
                image: 4
            }),
            "{m:?}"
        );
        assert_eq!(
            run(&square, &image_line),
            Err(Error::DegenerateHomography),
            "{m:?} with collinear image points"
        );
    }
}

/// A coordinate: usually moderate, sometimes extreme or non-finite.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -10.0f64..10.0,
        1 => prop::sample::select(vec![
            0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, f64::MAX, f64::MIN_POSITIVE,
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY,
        ]),
        1 => any::<f64>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_inputs_never_panic_nor_report_nan(
        pts in prop::collection::vec(([coordinate(), coordinate()], [coordinate(), coordinate()]), 0..9),
        seed in any::<u64>(),
    ) {
        let model: Vec<[f64; 2]> = pts.iter().map(|p| p.0).collect();
        let image: Vec<[f64; 2]> = pts.iter().map(|p| p.1).collect();
        let opts = MethodOptions::default().with_seed(seed);
        for m in FAMILY_B {
            if let Ok(c) = estimate(m, ModelPoints::Planar(&model), Observations::Normalized(&image), &opts) {
                prop_assert!(!c.is_empty());
                for cand in &c {
                    prop_assert!(cand.pose.r.iter().chain(cand.pose.t.iter()).all(|x| x.is_finite()));
                    prop_assert!(!cand.rms.is_nan());
                }
            }
        }
    }

    #[test]
    fn perturbed_scenes_never_panic(
        k in 0usize..1000,
        n in 4usize..12,
        noise in prop::sample::select(vec![0.0, 1e-9, 1e-3, 1e-1, 10.0]),
    ) {
        // Valid geometry with noise up to absurd levels: errors are fine, panics and NaN are not.
        let mut rng = rng(&format!("perturbed_scenes_never_panic/{k}"));
        let mut s = scene(&mut rng, n, Layout::Uniform);
        for q in &mut s.image {
            q[0] += noise * rng.normal();
            q[1] += noise * rng.normal();
        }
        for m in FAMILY_B {
            let opts = MethodOptions::default().with_seed(k as u64);
            if let Ok(c) = estimate(m, ModelPoints::Planar(&s.model), Observations::Normalized(&s.image), &opts) {
                for cand in &c {
                    prop_assert!(cand.pose.r.iter().chain(cand.pose.t.iter()).all(|x| x.is_finite()));
                    prop_assert!(!cand.rms.is_nan());
                }
            }
        }
    }
}
