//! `wholearm bench`: the pipeline against a bare rapier2d loop.

use std::path::PathBuf;

use clap::Args;

use wholearm::engine::{PolicyKind, EXACT_ENVS_PER_WORLD};

use super::{check_envs, check_envs_per_world, check_out_file, check_threads, load, out, outln};

/// `bench` arguments.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario files (default: both reference scenarios).
    pub scenarios: Vec<PathBuf>,
    /// Number of environments, one measurement per value (e.g. `256,1024,4096,16384`).
    #[arg(long, value_delimiter = ',', default_values_t = [4096])]
    pub envs: Vec<usize>,
    /// Environments per physics world (K), one measurement per value: by default 1 (one
    /// world per env), 16 (the exact default of every command) and 64.
    #[arg(long, value_delimiter = ',', default_values_t = [1, EXACT_ENVS_PER_WORLD, 64])]
    pub envs_per_world: Vec<usize>,
    /// Threads of the measured runs (the scaling baseline is 1).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 4.0)]
    pub seconds: f64,
    /// Leave the SARSA learner out (random actions only).
    #[arg(long)]
    pub no_learning: bool,
    /// rapier's stock parallel-colour thresholds instead of wholearm's (all colours
    /// parallel): measures what the setting gains; envs packed at K > 1 are then not exact.
    #[arg(long)]
    pub stock_colours: bool,
    /// One learner shared by every env (`train --envs N`'s update rule: every tick, the
    /// updates of every env that decided, in env order) instead of one per world.
    #[arg(long)]
    pub shared_learner: bool,
    /// Write the figures as JSON (an array, one entry per scenario).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Check that the cost stays flat as envs grow: fail (after printing every figure)
    /// when, at some K, a count's env steps per CPU-second fall below MIN × those of the
    /// fewest envs measured at that K (e.g. `--envs 256,16384 --no-learning --flat 0.8`).
    #[arg(long, value_name = "MIN")]
    pub flat: Option<f64>,
}

/// Longest measurement, s.
const MAX_SECONDS: f64 = 3600.0;

/// `wholearm bench`.
pub fn bench(a: BenchArgs) -> anyhow::Result<()> {
    anyhow::ensure!(!a.envs.is_empty(), "--envs: at least one count");
    for &n in &a.envs {
        check_envs(n)?;
    }
    anyhow::ensure!(
        !a.envs_per_world.is_empty(),
        "--envs-per-world: at least one K"
    );
    for &k in &a.envs_per_world {
        check_envs_per_world(k)?;
    }
    check_threads(a.threads)?;
    anyhow::ensure!(
        a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= MAX_SECONDS,
        "--seconds {}: more than 0 and at most {MAX_SECONDS}",
        a.seconds
    );
    if let Some(p) = &a.json {
        check_out_file(p, "--json")?;
    }
    if let Some(m) = a.flat {
        anyhow::ensure!(
            m.is_finite() && m > 0.0 && m <= 1.0,
            "--flat {m}: a share of the fewest envs' rate, more than 0 and at most 1"
        );
    }
    let mut flat_ok = true;
    let scenarios = if a.scenarios.is_empty() {
        vec![
            PathBuf::from("scenarios/dual_arm_large_box.ron"),
            PathBuf::from("scenarios/single_arm_small_box.ron"),
        ]
    } else {
        a.scenarios.clone()
    };
    // Every scenario is read before the first measurement.
    let loaded = scenarios
        .iter()
        .map(|p| load(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut json = Vec::new();
    for sc in loaded {
        let mut reports = Vec::new();
        let runs = a
            .envs
            .iter()
            .flat_map(|&n| a.envs_per_world.iter().map(move |&k| (n, k)));
        for (n, k) in runs {
            let mut cfg = wholearm_cli::bench::BenchConfig::new(sc.clone());
            cfg.envs = n;
            cfg.envs_per_world = k;
            cfg.threads = a.threads;
            cfg.seconds = a.seconds;
            if a.no_learning {
                cfg.policy = PolicyKind::Random;
            }
            cfg.stock_colours = a.stock_colours;
            cfg.shared_learner = a.shared_learner;
            let report = wholearm_cli::bench::run_bench(&cfg)?;
            out!("{}", report.table())?;
            outln!()?;
            json.push(report.to_json());
            if let Some(p) = &a.json {
                // Rewritten after every measurement so a later failure keeps what was
                // measured.
                let text = serde_json::to_string_pretty(&serde_json::Value::Array(json.clone()))?;
                wholearm::eval::write_atomic(p, text.as_bytes())?;
            }
            reports.push(report);
        }
        if reports.len() > 1 {
            out!("{}", wholearm_cli::bench::k_table(&reports))?;
            outln!()?;
        }
        if let Some(min) = a.flat {
            let rows: Vec<wholearm_cli::bench::FlatRow> = reports
                .iter()
                .map(|r| (r.envs, r.k, r.pipeline.env_steps_per_cpu_s))
                .collect();
            let (text, ok) = wholearm_cli::bench::flatness(&rows, min);
            out!("{text}")?;
            outln!()?;
            flat_ok &= ok;
        }
    }
    anyhow::ensure!(
        flat_ok,
        "--flat: the env steps per CPU-second fell below the share asked for (above)"
    );
    Ok(())
}
