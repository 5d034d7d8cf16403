//! `cargo bench --bench throughput`: [`wholearm_cli::bench::run_bench`] on both reference
//! scenarios at the defaults (4096 envs, K = 64, 2 threads, release), printing the tables
//! that BENCHMARKS.md records.
//!
//! Environment overrides: `WHOLEARM_BENCH_ENVS`, `WHOLEARM_BENCH_K`,
//! `WHOLEARM_BENCH_THREADS`, `WHOLEARM_BENCH_SECONDS`, `WHOLEARM_BENCH_POLICY`
//! (`random`, `base`, `learner`), and `WHOLEARM_BENCH_JSON=path` to write the reports
//! as a JSON array. A positional argument that does not match "throughput" (a criterion
//! filter meant for the other benches) skips this one.

use std::path::Path;

use wholearm::engine::PolicyKind;
use wholearm_cli::bench::{run_bench, BenchConfig};

fn env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok()?.parse().ok()
}

fn main() -> anyhow::Result<()> {
    let filters: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    if !filters.is_empty() && !filters.iter().any(|f| "throughput".contains(f.as_str())) {
        return Ok(());
    }
    // `cargo bench` passes `--bench`; under `cargo test --all-targets` the bench is a smoke
    // run: a tiny configuration, so the test suite checks that it works, not how fast.
    let smoke = !std::env::args().any(|a| a == "--bench");
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."));
    let mut reports = Vec::new();
    for name in ["dual_arm_large_box.ron", "single_arm_small_box.ron"] {
        let mut cfg = BenchConfig::load(root.join("scenarios").join(name))?;
        cfg.envs = env("WHOLEARM_BENCH_ENVS").unwrap_or(cfg.envs);
        cfg.envs_per_world = env("WHOLEARM_BENCH_K").unwrap_or(cfg.envs_per_world);
        cfg.threads = env("WHOLEARM_BENCH_THREADS").unwrap_or(cfg.threads);
        cfg.seconds = env("WHOLEARM_BENCH_SECONDS").unwrap_or(cfg.seconds);
        if smoke {
            cfg.envs = 32;
            cfg.envs_per_world = 16;
            cfg.seconds = 0.2;
            cfg.warmup_ticks = 10;
        }
        cfg.policy = match std::env::var("WHOLEARM_BENCH_POLICY").as_deref() {
            Err(_) => cfg.policy,
            Ok("random") => PolicyKind::Random,
            Ok("base") => PolicyKind::Base,
            Ok("learner") => PolicyKind::Learner { train: true },
            Ok(other) => anyhow::bail!(
                "WHOLEARM_BENCH_POLICY={other}: expected `random`, `base` or `learner`"
            ),
        };
        let r = run_bench(&cfg)?;
        println!("{}", r.table());
        reports.push(r.to_json());
    }
    if let Ok(path) = std::env::var("WHOLEARM_BENCH_JSON") {
        std::fs::write(&path, serde_json::to_string_pretty(&reports)?)?;
        println!("wrote {path}");
    }
    Ok(())
}
