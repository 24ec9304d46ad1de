//! The constant-velocity pose filter on seeded videos with ground truth
//! (`examples/support/trajectory.rs`): jitter at least halved, no lag on constant-velocity
//! motion, recovery within 3 frames of an abrupt stop, consistent covariances, gating of
//! inconsistent frames, restarts and typed errors.

#[path = "../examples/support/trajectory.rs"]
mod trajectory;

use nalgebra::{Matrix6, Vector3};
use planarpose::covariance::pose_difference;
use planarpose::pose::rvec_to_rotation;
use planarpose::rng::SplitMix64;
use planarpose::smoothing::{FilterOptions, PoseFilter, UpdateStatus};
use planarpose::{Error, Pose};

const RUNS: usize = 40;
const FRAMES: usize = 90;
const WARMUP: usize = 15;
const STOP: usize = 45;

#[test]
fn jitter_is_at_least_halved_without_lag() {
    for (name, motion) in [("slow", trajectory::SLOW), ("fast", trajectory::FAST)] {
        let (mut raw, mut filt) = ([0.0f64; 2], [0.0f64; 2]);
        let (mut lag_r, mut lag_t) = (0.0, 0.0);
        for r in 0..RUNS {
            let run = trajectory::run(
                &format!("jitter/{name}/{r}"),
                FRAMES,
                None,
                motion,
                FilterOptions::default(),
            );
            let (a, b) = trajectory::jitter(&run.raw, &run.truth, WARMUP);
            let (c, d) = trajectory::jitter(&run.filtered, &run.truth, WARMUP);
            // Per run medians would hide nothing here; RMS over runs as in the example.
            raw[0] += a * a;
            raw[1] += b * b;
            filt[0] += c * c;
            filt[1] += d * d;
            let (lr, lt) = trajectory::lag(&run.filtered, &run.truth, WARMUP);
            lag_r += lr / RUNS as f64;
            lag_t += lt / RUNS as f64;
            assert!(
                run.status[WARMUP..]
                    .iter()
                    .filter(|s| **s != UpdateStatus::Fused)
                    .count()
                    <= 3
            );
        }
        let ratio = [(filt[0] / raw[0]).sqrt(), (filt[1] / raw[1]).sqrt()];
        println!("{name}: jitter ratio rotation {:.2} translation {:.2}; lag {lag_r:.3} / {lag_t:.3} frames", ratio[0], ratio[1]);
        assert!(ratio[0] <= 0.5 && ratio[1] <= 0.5, "{name}: {ratio:?}");
        assert!(
            lag_r.abs() <= 1.0 && lag_t.abs() <= 1.0,
            "{name}: lag {lag_r} {lag_t}"
        );
        // Tighter than the requirement: a constant-velocity model has no lag on such motion.
        assert!(
            lag_r.abs() < 0.1 && lag_t.abs() < 0.1,
            "{name}: lag {lag_r} {lag_t}"
        );
    }
}

#[test]
fn recovers_within_three_frames_of_an_abrupt_stop() {
    for (name, motion) in [("slow", trajectory::SLOW), ("fast", trajectory::FAST)] {
        // More runs than elsewhere: the per-frame means are compared with each other.
        let runs = 120;
        let mut filt = [[0.0f64; 2]; 6];
        let mut raw = [0.0f64; 2];
        for r in 0..runs {
            let run = trajectory::run(
                &format!("stop/{name}/{r}"),
                FRAMES,
                Some(STOP),
                motion,
                FilterOptions::default(),
            );
            for (k, row) in filt.iter_mut().enumerate() {
                let (a, b) = trajectory::error(&run.filtered[STOP + k], &run.truth[STOP + k]);
                row[0] += a / runs as f64;
                row[1] += b / runs as f64;
            }
            for k in 1..=5 {
                let (a, b) = trajectory::error(&run.raw[STOP + k], &run.truth[STOP + k]);
                raw[0] += a / (5 * runs) as f64;
                raw[1] += b / (5 * runs) as f64;
            }
        }
        println!(
            "{name}: raw noise {:.3}° {:.3} mm; filtered after the stop:",
            raw[0].to_degrees(),
            1e3 * raw[1]
        );
        for (k, row) in filt.iter().enumerate() {
            println!("  +{k}: {:.3}° {:.3} mm", row[0].to_degrees(), 1e3 * row[1]);
        }
        // The fast stop shows (the prediction overshoots one frame, the frame is rejected and
        // the next restarts the filter); the slow one (1.7 mm a frame) is within the noise.
        if name == "fast" {
            assert!(filt[1][1] > 1.5 * raw[1], "{name}: no overshoot at +1?");
        }
        // ... and by the third frame the error is back to the per-frame noise level.
        for (k, row) in filt.iter().enumerate().skip(3) {
            assert!(
                row[0] <= 1.1 * raw[0] && row[1] <= 1.1 * raw[1],
                "{name}: +{k} {:?} vs {raw:?}",
                row
            );
        }
    }
}

#[test]
fn filtered_covariance_is_consistent_and_smaller_than_the_raw_one() {
    let mut rng = SplitMix64::from_name("filtered_covariance_is_consistent");
    let camera = trajectory::camera();
    let (mut nees, mut count) = (0.0, 0.0);
    for r in 0..RUNS {
        let truth = trajectory::truth(&mut rng, FRAMES, None, trajectory::SLOW);
        let mut f = PoseFilter::new(FilterOptions::default()).unwrap();
        for (k, p) in truth.iter().enumerate() {
            let (m, c) = trajectory::measure(&mut rng, &camera, p);
            f.predict(1.0 / trajectory::FPS).unwrap();
            let out = f.update(&m, &c).unwrap();
            if k >= WARMUP && out.status == UpdateStatus::Fused {
                let e = pose_difference(&out.pose, p);
                nees += e.dot(&out.covariance.cholesky().unwrap().solve(&e));
                count += 1.0;
                if r == 0 {
                    assert!(out.covariance.trace() < c.trace(), "frame {k}");
                }
            }
        }
    }
    let mean = nees / count;
    println!("mean NEES {mean:.2} (6 for a consistent filter)");
    assert!((4.5..=8.0).contains(&mean), "mean NEES {mean}");
}

fn measurement(pose: &Pose) -> Matrix6<f64> {
    let _ = pose;
    Matrix6::from_diagonal(&nalgebra::Vector6::new(1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6))
}

#[test]
fn inconsistent_frames_are_reported_not_fused_and_a_second_one_restarts() {
    let mut f = PoseFilter::new(FilterOptions::default()).unwrap();
    assert!(!f.is_started());
    f.predict(0.1).unwrap(); // nothing to predict yet
    let p0 = Pose::new(
        rvec_to_rotation(&Vector3::new(0.3, 0.1, 0.0)),
        Vector3::new(0.0, 0.0, 0.5),
    );
    let out = f.update(&p0, &measurement(&p0)).unwrap();
    assert_eq!((out.status, out.mahalanobis2), (UpdateStatus::Started, 0.0));
    assert_eq!(out.pose, p0);
    for _ in 0..5 {
        f.predict(1.0 / 30.0).unwrap();
        assert_eq!(
            f.update(&p0, &measurement(&p0)).unwrap().status,
            UpdateStatus::Fused
        );
    }
    let before = f.estimate().unwrap().unwrap();
    // The other branch of the ambiguity, 40° away: far outside the gate.
    let flipped = Pose::new(rvec_to_rotation(&Vector3::new(-0.4, 0.1, 0.0)), p0.t);
    f.predict(1.0 / 30.0).unwrap();
    let predicted = f.estimate().unwrap().unwrap();
    let out = f.update(&flipped, &measurement(&flipped)).unwrap();
    assert_eq!(out.status, UpdateStatus::Rejected);
    assert!(out.mahalanobis2 > f.gate());
    assert_eq!(out.pose, predicted.0);
    assert!(out.pose.rotation_distance(&before.0) < 1e-6);
    // A consistent frame clears the count.
    f.predict(1.0 / 30.0).unwrap();
    assert_eq!(
        f.update(&p0, &measurement(&p0)).unwrap().status,
        UpdateStatus::Fused
    );
    // Two inconsistent frames in a row: the second restarts from itself.
    f.predict(1.0 / 30.0).unwrap();
    assert_eq!(
        f.update(&flipped, &measurement(&flipped)).unwrap().status,
        UpdateStatus::Rejected
    );
    f.predict(1.0 / 30.0).unwrap();
    let out = f.update(&flipped, &measurement(&flipped)).unwrap();
    assert_eq!(out.status, UpdateStatus::Restarted);
    assert_eq!(out.pose, flipped);
    // Never restarting: it keeps rejecting.
    let mut opts = FilterOptions::default();
    opts.restart_after_rejections = 0;
    let mut g = PoseFilter::new(opts).unwrap();
    g.update(&p0, &measurement(&p0)).unwrap();
    for _ in 0..10 {
        g.predict(1.0 / 30.0).unwrap();
        g.update(&p0, &measurement(&p0)).unwrap();
    }
    for _ in 0..4 {
        g.predict(1.0 / 30.0).unwrap();
        assert_eq!(
            g.update(&flipped, &measurement(&flipped)).unwrap().status,
            UpdateStatus::Rejected
        );
    }
    g.reset();
    assert!(!g.is_started() && g.estimate().is_none());
    assert_eq!(
        g.update(&flipped, &measurement(&flipped)).unwrap().status,
        UpdateStatus::Started
    );
}

#[test]
fn a_gap_widens_the_prediction() {
    let mut f = PoseFilter::new(FilterOptions::default()).unwrap();
    let p0 = Pose::new(
        rvec_to_rotation(&Vector3::new(0.3, 0.1, 0.0)),
        Vector3::new(0.0, 0.0, 0.5),
    );
    f.update(&p0, &measurement(&p0)).unwrap();
    f.predict(1.0 / 30.0).unwrap();
    let short = f.estimate().unwrap().unwrap().1.trace();
    f.predict(2.0).unwrap();
    let long = f.estimate().unwrap().unwrap().1.trace();
    assert!(long > 100.0 * short, "{short} {long}");
    // After a 2 s gap a 10° jump is within the gate.
    let moved = Pose::new(
        rvec_to_rotation(&Vector3::new(0.47, 0.1, 0.0)),
        p0.t + Vector3::new(0.02, 0.0, 0.0),
    );
    assert_eq!(
        f.update(&moved, &measurement(&moved)).unwrap().status,
        UpdateStatus::Fused
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut opts = FilterOptions::default();
    opts.gate_probability = 1.0;
    assert!(matches!(
        PoseFilter::new(opts),
        Err(Error::InvalidOption(_))
    ));
    let mut opts = FilterOptions::default();
    opts.angular_acceleration = -1.0;
    assert!(matches!(
        PoseFilter::new(opts),
        Err(Error::InvalidOption(_))
    ));
    let mut f = PoseFilter::new(FilterOptions::default()).unwrap();
    assert!(matches!(f.predict(-1.0), Err(Error::InvalidOption(_))));
    assert!(matches!(f.predict(f64::NAN), Err(Error::InvalidOption(_))));
    let p0 = Pose::new(
        rvec_to_rotation(&Vector3::new(0.3, 0.1, 0.0)),
        Vector3::new(0.0, 0.0, 0.5),
    );
    let mut not_spd = measurement(&p0);
    not_spd[(2, 2)] = -1e-4;
    assert!(matches!(f.update(&p0, &not_spd), Err(Error::Covariance(_))));
    let mut asym = measurement(&p0);
    asym[(0, 1)] = 1e-5;
    assert!(matches!(f.update(&p0, &asym), Err(Error::Covariance(_))));
    let mut nan = measurement(&p0);
    nan[(4, 4)] = f64::NAN;
    assert!(matches!(f.update(&p0, &nan), Err(Error::NonFinite { .. })));
    let bad = Pose::new(p0.r, Vector3::new(f64::INFINITY, 0.0, 1.0));
    assert!(matches!(
        f.update(&bad, &measurement(&p0)),
        Err(Error::NonFinite { .. })
    ));
    assert!(!f.is_started());
}
