//! `solve_ransac`: accuracy under outliers against the oracle (maximum likelihood on the true
//! inliers), determinism per seed, degenerate samples, typed errors, PROSAC, distortion, and
//! Zhang's real corners with injected outliers. Scenes: `examples/support/scenes.rs` (the same
//! as the timing example's), seeded from the test's name.

#[path = "../examples/support/scenes.rs"]
mod scenes;

use nalgebra::{Matrix3, Vector2};
use planarpose::plane::ModelPoints;
use planarpose::rng::SplitMix64;
use planarpose::robust::{minimal_poses, sample_in_general_position, solve_ransac, RansacOptions};
use planarpose::{solve, Camera, Error, Pose, SolveOptions};
use std::path::PathBuf;

/// Rotation error (degrees) of the RANSAC pose and of the oracle: the ML pose of the true inliers.
fn errors(s: &scenes::Scene, camera: &Camera, opts: &RansacOptions<'_>) -> (f64, f64) {
    let sol = solve_ransac(ModelPoints::Planar(&s.model), &s.image, camera, opts)
        .unwrap_or_else(|e| panic!("solve_ransac failed: {e}"));
    let (m, i): (Vec<[f64; 2]>, Vec<[f64; 2]>) = s
        .model
        .iter()
        .zip(&s.image)
        .zip(&s.outlier)
        .filter(|(_, &o)| !o)
        .map(|((m, i), _)| (*m, *i))
        .unzip();
    let oracle = solve(
        ModelPoints::Planar(&m),
        &i,
        camera,
        &SolveOptions::default().with_refine(true),
    )
    .unwrap();
    (
        scenes::pose_error(&sol.solution.best().pose, &s.truth).0,
        scenes::pose_error(&oracle.best().pose, &s.truth).0,
    )
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Success (< 1°) and median rotation error against the oracle's over `trials` scenes.
fn check_grid(name: &str, camera: &Camera, n: usize, ratios: &[f64], trials: usize) {
    for &ratio in ratios {
        let mut rng = SplitMix64::from_name(&format!("{name}/{n}/{ratio}"));
        let (mut ours, mut oracle) = (Vec::new(), Vec::new());
        for trial in 0..trials {
            let s = scenes::scene(&mut rng, camera, n, ratio, 1.0);
            let mut opts = RansacOptions::default();
            opts.seed = trial as u64;
            let (a, b) = errors(&s, camera, &opts);
            ours.push(a);
            oracle.push(b);
        }
        let ok = |v: &[f64]| v.iter().filter(|&&e| e < 1.0).count() as f64 / v.len() as f64;
        let (s_ours, s_oracle) = (ok(&ours), ok(&oracle));
        let (m_ours, m_oracle) = (median(&mut ours), median(&mut oracle));
        println!(
            "n {n} outliers {ratio}: success {s_ours:.3} (oracle {s_oracle:.3}), median {m_ours:.4}° (oracle {m_oracle:.4}°)"
        );
        assert!(
            s_ours >= s_oracle - 0.1,
            "n {n} outliers {ratio}: success {s_ours} vs oracle {s_oracle}"
        );
        assert!(
            m_ours <= 1.25 * m_oracle,
            "n {n} outliers {ratio}: median {m_ours}° vs oracle {m_oracle}°"
        );
        // Far outliers never win: the worst error stays bounded (one wrong consensus in 40
        // would show as tens of degrees).
        assert!(
            ours[ours.len() - 1] < 10.0,
            "n {n} outliers {ratio}: worst {}°",
            ours[ours.len() - 1]
        );
    }
}

#[test]
fn n50_up_to_70_percent_outliers_as_accurate_as_the_oracle() {
    let camera = scenes::camera(&[]);
    check_grid("n50", &camera, 50, &[0.0, 0.3, 0.5, 0.7], 40);
}

#[test]
fn n200_up_to_80_percent_outliers_as_accurate_as_the_oracle() {
    let camera = scenes::camera(&[]);
    check_grid("n200", &camera, 200, &[0.0, 0.1, 0.3, 0.5, 0.7, 0.8], 40);
}

#[test]
fn n1000_up_to_80_percent_outliers_as_accurate_as_the_oracle() {
    let camera = scenes::camera(&[]);
    check_grid("n1000", &camera, 1000, &[0.0, 0.3, 0.7, 0.8], 20);
}

#[test]
fn distortion_is_modelled_in_the_threshold_and_the_pose() {
    let camera = scenes::camera(&[-0.25, 0.08, 1e-3, -5e-4, 0.0]);
    check_grid("distortion", &camera, 200, &[0.0, 0.5], 30);
}

#[test]
fn the_inlier_mask_finds_the_true_inliers() {
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("the_inlier_mask_finds_the_true_inliers");
    for _ in 0..20 {
        let s = scenes::scene(&mut rng, &camera, 300, 0.4, 0.5);
        let sol = solve_ransac(
            ModelPoints::Planar(&s.model),
            &s.image,
            &camera,
            &RansacOptions::default(),
        )
        .unwrap();
        let (mut true_in, mut found_in, mut false_in) = (0, 0, 0);
        for (i, &out) in s.outlier.iter().enumerate() {
            if !out {
                true_in += 1;
                found_in += sol.inliers[i] as usize;
            } else {
                false_in += sol.inliers[i] as usize;
            }
        }
        // σ = 0.5 px and τ = 2 px: a true inlier falls outside with probability e^(−8) ≈ 3e-4.
        assert!(
            found_in as f64 >= 0.99 * true_in as f64,
            "{found_in} of {true_in}"
        );
        assert!(false_in <= 2, "{false_in} outliers taken as inliers");
        assert_eq!(sol.num_inliers, sol.inliers.iter().filter(|&&b| b).count());
        assert!((sol.inlier_ratio - sol.num_inliers as f64 / 300.0).abs() < 1e-15);
        // The covariance over the inliers is centred on their ML pose, which the (Tukey-refined)
        // best candidate is well inside of.
        let cov = sol
            .covariances(
                ModelPoints::Planar(&s.model),
                &s.image,
                &camera,
                &planarpose::covariance::CovarianceOptions::default(),
            )
            .unwrap();
        let d2 = cov[0].mahalanobis2(&sol.solution.best().pose).unwrap();
        assert!(d2 < 0.5, "{d2}");
        assert_eq!(cov[0].dof, 2 * sol.num_inliers - 6);
        assert!((cov[0].sigma - 0.5).abs() < 0.1, "σ̂ {}", cov[0].sigma);
        // Both candidates are scored on the inliers; the best fits them to the noise level.
        let best = sol.solution.best();
        assert!(best.rms < 1.0 && best.in_front, "rms {}", best.rms);
        assert!(sol.solution.alternative().rms >= best.rms);
    }
}

#[test]
fn the_same_seed_gives_the_same_result() {
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("the_same_seed_gives_the_same_result");
    let s = scenes::scene(&mut rng, &camera, 200, 0.6, 1.0);
    let mut opts = RansacOptions::default();
    opts.seed = 42;
    let run = |o: &RansacOptions<'_>| {
        solve_ransac(ModelPoints::Planar(&s.model), &s.image, &camera, o).unwrap()
    };
    let a = run(&opts);
    let b = run(&opts);
    assert_eq!(a, b);
    opts.seed = 43;
    let c = run(&opts);
    // Another seed draws other samples (another iteration count) but finds the same consensus.
    assert!(
        c.solution
            .best()
            .pose
            .rotation_distance(&a.solution.best().pose)
            < 0.2f64.to_radians()
    );
    assert_ne!((a.iterations, a.solution), (c.iterations, c.solution));
}

#[test]
fn samples_not_in_general_position_are_rejected() {
    let v = |x: f64, y: f64| Vector2::new(x, y);
    let square = [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
    let image = [v(0.1, 0.1), v(0.3, 0.1), v(0.3, 0.3), v(0.1, 0.3)];
    assert!(sample_in_general_position(&square, &image));
    assert!(minimal_poses(&square, &image).is_some());
    // Three model points on a line (a row of a grid board), and nearly so (0.05 % height).
    let row = [v(0.0, 0.0), v(1.0, 0.0), v(2.0, 0.0), v(0.0, 1.0)];
    assert!(!sample_in_general_position(&row, &image));
    assert!(minimal_poses(&row, &image).is_none());
    let near_row = [v(0.0, 0.0), v(1.0, 0.0005), v(2.0, 0.0), v(0.0, 1.0)];
    assert!(!sample_in_general_position(&near_row, &image));
    let thin_but_fine = [v(0.0, 0.0), v(1.0, 0.01), v(2.0, 0.0), v(0.0, 1.0)];
    let its_image = thin_but_fine.map(|p| v(0.1 + 0.2 * p.x, 0.2 - 0.2 * p.y));
    assert!(sample_in_general_position(&thin_but_fine, &its_image));
    assert!(!sample_in_general_position(&thin_but_fine, &image));
    // Three image points on a line.
    let image_row = [v(0.1, 0.1), v(0.2, 0.2), v(0.3, 0.3), v(0.1, 0.3)];
    assert!(!sample_in_general_position(&square, &image_row));
    // Two coincident points.
    let twice = [v(0.1, 0.1), v(0.1, 0.1), v(0.3, 0.3), v(0.1, 0.3)];
    assert!(!sample_in_general_position(&square, &twice));
    // One point moved across a diagonal: some triangles keep their orientation and some flip,
    // which no homography of points in front of the camera does.
    let crossed = [v(0.1, 0.1), v(0.3, 0.1), v(0.1, 0.3), v(0.3, 0.3)];
    assert!(!sample_in_general_position(&square, &crossed));
    // A mirror image (every orientation flipped) is a valid view of the plane from behind.
    let mirrored = image.map(|p| v(-p.x, p.y));
    assert!(sample_in_general_position(&square, &mirrored));
}

#[test]
fn all_outliers_give_the_typed_error() {
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("all_outliers_give_the_typed_error");
    for n in [20usize, 100, 500] {
        let s = scenes::scene(&mut rng, &camera, n, 1.0, 1.0);
        let r = solve_ransac(
            ModelPoints::Planar(&s.model),
            &s.image,
            &camera,
            &RansacOptions::default(),
        );
        match r {
            Err(Error::NoConsensus { inliers, needed }) => {
                assert!(inliers < needed && needed == 5, "{inliers} {needed}")
            }
            other => panic!("n {n}: expected NoConsensus, got {other:?}"),
        }
    }
    // Image points all on a line: every sample is degenerate.
    let model: Vec<[f64; 2]> = (0..30).map(|i| [(i % 6) as f64, (i / 6) as f64]).collect();
    let image: Vec<[f64; 2]> = (0..30).map(|i| [100.0 + 7.0 * i as f64, 200.0]).collect();
    let mut opts = RansacOptions::default();
    opts.max_iterations = 25;
    assert!(matches!(
        solve_ransac(ModelPoints::Planar(&model), &image, &camera, &opts),
        Err(Error::NoConsensus { inliers: 0, .. })
    ));
}

#[test]
fn bad_input_and_options_are_typed_errors() {
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("bad_input_and_options_are_typed_errors");
    let s = scenes::scene(&mut rng, &camera, 20, 0.2, 1.0);
    let m = ModelPoints::Planar(&s.model);
    let run = |o: &RansacOptions<'_>| solve_ransac(m, &s.image, &camera, o);
    let mut o = RansacOptions::default();
    o.threshold = 0.0;
    assert!(matches!(run(&o), Err(Error::InvalidOption(_))));
    let mut o = RansacOptions::default();
    o.confidence = 1.0;
    assert!(matches!(run(&o), Err(Error::InvalidOption(_))));
    let mut o = RansacOptions::default();
    o.min_inliers = 3;
    assert!(matches!(run(&o), Err(Error::InvalidOption(_))));
    // More inliers asked for than correspondences given: named up front, not "no consensus".
    let mut o = RansacOptions::default();
    o.min_inliers = 21;
    match run(&o) {
        Err(Error::InvalidOption(m)) => {
            assert!(m.contains("exceeds the 20 correspondences"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    let short = [1.0; 5];
    assert!(matches!(
        run(&RansacOptions::with_quality(&short)),
        Err(Error::InvalidOption(_))
    ));
    let mut nan = vec![1.0; 20];
    nan[3] = f64::NAN;
    assert_eq!(
        run(&RansacOptions::with_quality(&nan)),
        Err(Error::NonFinite {
            what: "quality",
            index: 3
        })
    );
    let mut image = s.image.clone();
    image[7][1] = f64::INFINITY;
    assert_eq!(
        solve_ransac(m, &image, &camera, &RansacOptions::default()),
        Err(Error::NonFinite {
            what: "image_points",
            index: 7
        })
    );
    assert!(matches!(
        solve_ransac(m, &s.image[..19], &camera, &RansacOptions::default()),
        Err(Error::CountMismatch { .. })
    ));
    assert!(matches!(
        solve_ransac(
            ModelPoints::Planar(&s.model[..3]),
            &s.image[..3],
            &camera,
            &RansacOptions::default()
        ),
        Err(Error::TooFewPoints { .. })
    ));
}

#[test]
fn prosac_finds_the_consensus_within_a_small_budget() {
    // 80 % outliers need ~9000 uniform hypotheses; with a budget of 25 uniform sampling
    // mostly fails, while PROSAC, drawing from the best-ranked correspondences first, succeeds.
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("prosac_finds_the_consensus_within_a_small_budget");
    let (mut plain_ok, mut ranked_ok) = (0usize, 0usize);
    let trials = 20;
    for trial in 0..trials {
        let s = scenes::scene(&mut rng, &camera, 300, 0.8, 1.0);
        // A noisy ranking: inliers score higher on average, not always.
        let quality: Vec<f64> = s
            .outlier
            .iter()
            .map(|&o| if o { 0.0 } else { 1.0 } + 0.8 * rng.uniform())
            .collect();
        let mut opts = RansacOptions::default();
        opts.seed = trial;
        opts.max_iterations = 25;
        let good = |r: Result<planarpose::RobustSolution, Error>| {
            r.map(|sol| scenes::pose_error(&sol.solution.best().pose, &s.truth).0 < 1.0)
                .unwrap_or(false) as usize
        };
        plain_ok += good(solve_ransac(
            ModelPoints::Planar(&s.model),
            &s.image,
            &camera,
            &opts,
        ));
        opts.quality = Some(&quality);
        ranked_ok += good(solve_ransac(
            ModelPoints::Planar(&s.model),
            &s.image,
            &camera,
            &opts,
        ));
    }
    println!("successes in {trials}: uniform {plain_ok}, PROSAC {ranked_ok}");
    assert!(
        ranked_ok >= trials as usize - 1,
        "PROSAC {ranked_ok} of {trials}"
    );
    assert!(
        plain_ok * 2 < ranked_ok,
        "uniform {plain_ok} vs PROSAC {ranked_ok}"
    );
}

#[test]
fn user_frame_and_3d_planes_round_trip() {
    // The same scene with the model on a tilted 3D plane far from the origin.
    let camera = scenes::camera(&[]);
    let mut rng = SplitMix64::from_name("user_frame_and_3d_planes_round_trip");
    let s = scenes::scene(&mut rng, &camera, 150, 0.5, 0.5);
    let frame = Pose::new(
        planarpose::pose::rvec_to_rotation(&nalgebra::Vector3::new(0.3, -0.7, 1.1)),
        nalgebra::Vector3::new(5.0, -2.0, 9.0),
    );
    let model3: Vec<[f64; 3]> = s
        .model
        .iter()
        .map(|m| {
            let x = frame.transform(&nalgebra::Vector3::new(m[0], m[1], 0.0));
            [x.x, x.y, x.z]
        })
        .collect();
    let a = solve_ransac(
        ModelPoints::Planar(&s.model),
        &s.image,
        &camera,
        &RansacOptions::default(),
    )
    .unwrap();
    let b = solve_ransac(
        ModelPoints::Spatial(&model3),
        &s.image,
        &camera,
        &RansacOptions::default(),
    )
    .unwrap();
    // Pose of the 3D model composed with the frame is the pose of the planar model.
    let composed = b.solution.best().pose.compose(&frame);
    assert!(composed.rotation_distance(&a.solution.best().pose) < 1e-3f64.to_radians());
    assert!(
        (composed.t - a.solution.best().pose.t).norm() < 1e-5 * a.solution.best().pose.t.norm()
    );
    assert_eq!(a.inliers, b.inliers);
}

/// Zhang's data: `PLANARPOSE_DATA`, else `../shared/data` beside the repository, else
/// `/work/shared/data`.
fn zhang_dir() -> Option<PathBuf> {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let candidates = [
        std::env::var_os("PLANARPOSE_DATA").map(PathBuf::from),
        Some(repo.join("../shared/data")),
        Some(PathBuf::from("/work/shared/data")),
    ];
    candidates
        .into_iter()
        .flatten()
        .map(|d| d.join("zhang_calibration"))
        .find(|d| d.join("Model.txt").exists())
}

fn numbers(path: &PathBuf) -> Vec<f64> {
    std::fs::read_to_string(path)
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect()
}

#[test]
fn zhang_corners_with_injected_outliers() {
    let Some(dir) = zhang_dir() else {
        eprintln!("SKIPPED: Zhang's calibration data not found (set PLANARPOSE_DATA or lay shared/data beside the repository)");
        return;
    };
    let model: Vec<[f64; 2]> = numbers(&dir.join("Model.txt"))
        .chunks(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let cal = numbers(&dir.join("calibration-result-zhang-withdistortion.txt"));
    let k = Matrix3::new(cal[0], cal[1], cal[3], 0.0, cal[2], cal[4], 0.0, 0.0, 1.0);
    let camera = Camera::new(k, &[cal[5], cal[6], 0.0, 0.0]).unwrap();
    let mut rng = SplitMix64::from_name("zhang_corners_with_injected_outliers");
    let mut worst = 0.0f64;
    for view in 0..5 {
        let b = 7 + 12 * view;
        let r = Matrix3::from_row_slice(&cal[b..b + 9]);
        let truth = Pose::new(
            r,
            nalgebra::Vector3::new(cal[b + 9], cal[b + 10], cal[b + 11]),
        );
        let clean: Vec<[f64; 2]> = numbers(&dir.join(format!("data{}.txt", view + 1)))
            .chunks(2)
            .map(|c| [c[0], c[1]])
            .collect();
        assert_eq!(clean.len(), 256);
        for ratio in [0.1, 0.3, 0.5] {
            let mut image = clean.clone();
            let mut outlier = vec![false; 256];
            let mut placed = 0;
            while placed < (ratio * 256.0) as usize {
                let i = rng.below(256);
                if !outlier[i] {
                    outlier[i] = true;
                    // Anywhere in the image at least 5 px from the true corner.
                    loop {
                        let p = [rng.range(0.0, 640.0), rng.range(0.0, 480.0)];
                        if (p[0] - clean[i][0]).hypot(p[1] - clean[i][1]) > 5.0 {
                            image[i] = p;
                            break;
                        }
                    }
                    placed += 1;
                }
            }
            let sol = solve_ransac(
                ModelPoints::Planar(&model),
                &image,
                &camera,
                &RansacOptions::default(),
            )
            .unwrap();
            let (rot, tr) = scenes::pose_error(&sol.solution.best().pose, &truth);
            println!(
                "view {} outliers {ratio}: {rot:.4}° {:.4} %, {} inliers",
                view + 1,
                100.0 * tr,
                sol.num_inliers
            );
            worst = worst.max(rot);
            // The corners fit Zhang's model to 0.21–0.54 px RMS: every true corner is an inlier.
            let kept = (0..256).filter(|&i| !outlier[i] && sol.inliers[i]).count();
            assert!(kept as f64 >= 0.97 * (256 - placed) as f64, "kept {kept}");
            assert!((0..256).all(|i| !(outlier[i] && sol.inliers[i])));
            // The clean data's own ML pose is within 0.1° of the published one.
            assert!(rot < 0.15 && tr < 6e-4, "view {view}: {rot}° {tr}");
        }
    }
    println!("worst rotation error {worst:.4}°");
}
