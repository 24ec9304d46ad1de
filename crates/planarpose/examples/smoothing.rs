//! Jitter, lag and recovery of the constant-velocity pose filter (default options) on seeded
//! videos of a moving 10 cm marker 0.5 m away (0.5 px corner noise, 30 fps), against the raw
//! per-frame poses (`examples/support/trajectory.rs`): slow (12°/s, 5 cm/s) and fast (48°/s,
//! 10 cm/s) motion, and an abrupt stop of each.
//!
//!     cargo run --release -p planarpose --example smoothing [-- --runs 50]

#[path = "support/trajectory.rs"]
mod trajectory;

use planarpose::smoothing::FilterOptions;

pub const FRAMES: usize = 90;
pub const WARMUP: usize = 15;
pub const STOP: usize = 45;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(50);
    let opts = FilterOptions::default();
    for (label, motion) in [
        ("slow (12°/s, 5 cm/s)", trajectory::SLOW),
        ("fast (48°/s, 10 cm/s)", trajectory::FAST),
    ] {
        let (mut jr, mut jt, mut lr, mut lt) = ([0.0; 2], [0.0; 2], 0.0, 0.0);
        let mut after = [[0.0f64; 4]; 6];
        for r in 0..runs {
            let cv = trajectory::run(
                &format!("cv{}/{r}", motion.degrees_per_second),
                FRAMES,
                None,
                motion,
                opts,
            );
            for (i, est) in [&cv.raw, &cv.filtered].into_iter().enumerate() {
                let (a, b) = trajectory::jitter(est, &cv.truth, WARMUP);
                jr[i] += a * a / runs as f64;
                jt[i] += b * b / runs as f64;
            }
            let (a, b) = trajectory::lag(&cv.filtered, &cv.truth, WARMUP);
            lr += a / runs as f64;
            lt += b / runs as f64;
            let st = trajectory::run(
                &format!("stop{}/{r}", motion.degrees_per_second),
                FRAMES,
                Some(STOP),
                motion,
                opts,
            );
            for (k, row) in after.iter_mut().enumerate() {
                let f = STOP + k;
                let (fr, ft) = trajectory::error(&st.filtered[f], &st.truth[f]);
                let (rr, rt) = trajectory::error(&st.raw[f], &st.truth[f]);
                row[0] += fr.to_degrees() / runs as f64;
                row[1] += 1e3 * ft / runs as f64;
                row[2] += rr.to_degrees() / runs as f64;
                row[3] += 1e3 * rt / runs as f64;
            }
        }
        println!("\n{label}, {runs} runs of {FRAMES} frames (statistics from frame {WARMUP}):\n");
        println!("| RMS frame-to-frame jitter | raw | filtered | ratio |\n|---|---|---|---|");
        println!(
            "| rotation (deg) | {:.3} | {:.3} | {:.2} |",
            jr[0].sqrt().to_degrees(),
            jr[1].sqrt().to_degrees(),
            (jr[1] / jr[0]).sqrt()
        );
        println!(
            "| translation (mm) | {:.3} | {:.3} | {:.2} |",
            1e3 * jt[0].sqrt(),
            1e3 * jt[1].sqrt(),
            (jt[1] / jt[0]).sqrt()
        );
        println!("\nlag on constant-velocity motion: rotation {lr:.3} frames, translation {lt:.3} frames");
        println!("\nabrupt stop after frame {STOP}: mean error per frame\n");
        println!("| frame | filtered (deg) | filtered (mm) | raw (deg) | raw (mm) |\n|---|---|---|---|---|");
        for (k, row) in after.iter().enumerate() {
            println!(
                "| +{k} | {:.3} | {:.3} | {:.3} | {:.3} |",
                row[0], row[1], row[2], row[3]
            );
        }
    }
}
