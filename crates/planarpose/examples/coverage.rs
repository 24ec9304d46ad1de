//! The README's covariance coverage table: for each configuration of
//! `examples/support/coverage.rs`, the fraction of seeded trials whose true pose lies inside
//! the 95 % χ²₆ ellipsoid of the covariance (target 95 %).
//!
//!     cargo run --release -p planarpose --example coverage [-- --trials 2000]

#[path = "support/coverage.rs"]
mod coverage;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trials = args
        .iter()
        .position(|a| a == "--trials")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    println!(
        "| configuration | σ (px) | ML pose, both branches (`solution_covariances`) | ML pose, σ²(JᵀJ)⁻¹ alone | IPPE pose, §3.2 closed form |"
    );
    println!("|---|---|---|---|---|");
    for (c, _) in coverage::CONFIGS {
        let r = coverage::run(c, trials, c.name);
        println!(
            "| {} | {}{} | {:.1} % | {:.1} % | {:.1} % |",
            c.name,
            c.sigma_px,
            if c.estimate_sigma { " (estimated)" } else { "" },
            100.0 * r.ml,
            100.0 * r.single,
            100.0 * r.local
        );
    }
    println!("\n{trials} trials per configuration; the true branch's candidate in each trial.");
}
