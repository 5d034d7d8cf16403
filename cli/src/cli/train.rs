//! `wholearm train`: train one seed, save the policy, evaluate it beside the base policy.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use wholearm::eval::{Summary, BASE_POLICY};
use wholearm::scenario::scenario_stem;
use wholearm::train::{load_policy, save_policy, train_seeds, TrainOptions, TrainRun};
use wholearm_cli::plot::{line_chart, Series};
use wholearm_cli::report::{write_curve, write_results};

use super::{
    load, out, outln, prepare_out_dir, Overrides, PassProgress, ScenarioArg, SeedArg, ThreadsArg,
    TrainWorldsArg,
};

/// `train` arguments.
#[derive(Args, Debug)]
#[command(after_help = format!("The `base` policy: {BASE_POLICY}."))]
pub struct TrainArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    #[command(flatten)]
    pub overrides: Overrides,
    /// Warm start from a saved policy (resume training: its step size and decision
    /// count carry on).
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// With `--init`: the passes the saved policy has done, so the passes continue its
    /// numbering (starts and random streams) and the result equals an uninterrupted run.
    #[arg(long, default_value_t = 0)]
    pub first_pass: usize,
    /// Evaluate the greedy policy over the test points after every N passes (and the last) for the
    /// curve (0: only after the last pass).
    #[arg(long, default_value_t = 5)]
    pub eval_every: usize,
    #[command(flatten)]
    pub streams: SeedArg,
    /// Output folder (default: runs/<scenario>-train-<case>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub worlds: TrainWorldsArg,
    #[command(flatten)]
    pub workers: ThreadsArg,
}

/// `wholearm train`.
pub fn train(a: TrainArgs) -> anyhow::Result<()> {
    let mut sc = load(&a.scenario.path)?;
    a.overrides.apply(&mut sc, &a.scenario.path)?;
    a.workers.check()?;
    a.worlds.check()?;
    let case = sc.learner.case;
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-train-{}",
            scenario_stem(&a.scenario.path),
            case.name()
        ))
    });
    let init = match &a.init {
        Some(p) => Some(load_policy(p, &sc)?),
        None => None,
    };
    prepare_out_dir(&out)?;
    wholearm::eval::write_atomic(&out.join("config.ron"), sc.to_ron_string().as_bytes())?;
    let rotation = sc.test_region.rotation;
    let (_, base) = wholearm::eval::evaluate_base(&sc, rotation, a.workers.threads)?;
    let passes = sc.learner.episodes;
    let bar = PassProgress::new(passes as u64)?;
    let opts = TrainOptions {
        init,
        first_pass: a.first_pass,
        envs_per_world: a.worlds.envs_per_world,
        ..TrainOptions::new(a.eval_every, a.workers.threads)
    };
    let t0 = Instant::now();
    let run = train_seeds(&sc, &[a.streams.seed], &opts, &|r| bar.pass(r))?.remove(0);
    bar.finish();
    let wall = t0.elapsed().as_secs_f64();
    write_curve(&out, &run)?;
    write_results(&out, &run.summary, &run.records)?;
    write_train_plot(&out, &run, &base)?;
    let learner = run.learner.as_ref().context("train keeps its learner")?;
    if let Some(d) = run.diverged {
        // A policy.bin of an earlier run in the folder is not this run's.
        wholearm::eval::remove_stale(&out.join("policy.bin"))?;
        anyhow::bail!(
            "the learner of seed {} {d}: no policy saved; the curve, episodes and summary \
             are in {} (a smaller step size, --alpha, or fewer envs, --envs, keeps it finite)",
            a.streams.seed,
            out.display()
        );
    }
    save_policy(&out.join("policy.bin"), &sc, learner)
        .with_context(|| format!("the learner of seed {}", a.streams.seed))?;
    let train_secs = run.passes.last().map_or(0.0, |p| p.train_secs);
    let env_steps: u64 = run.passes.iter().map(|p| p.env_steps).sum();
    outln!(
        "trained {passes} passes ({} episodes, {env_steps} env-steps, {} env{}, case {}) in {train_secs:.2} s, {:.0} k env-steps/s ({wall:.2} s with evaluations)",
        run.episodes.len(),
        sc.learner.envs,
        if sc.learner.envs == 1 { "" } else { "s" },
        case.name(),
        env_steps as f64 / train_secs.max(1e-9) / 1e3
    )?;
    out!("{}", side_by_side(&run.summary, &base))?;
    outln!("base policy            {BASE_POLICY}")?;
    outln!("wrote                  {}", out.display())?;
    Ok(())
}

/// The learned policy's figures beside the base policy's.
fn side_by_side(l: &Summary, b: &Summary) -> String {
    let f = |s: &Summary| {
        format!(
            "{:.1}% ({})|{}|{:.1}%|{}|{}/{}/{}|{:.3}|{:.2}",
            100.0 * s.success_rate,
            s.successes,
            s.hold_rate
                .map_or("not tested".to_string(), |h| format!("{:.1}%", 100.0 * h)),
            100.0 * s.closure_rate,
            s.lift_rate
                .map_or("not tested".to_string(), |h| format!("{:.1}%", 100.0 * h)),
            s.failures.timeout,
            s.failures.arms_touch,
            s.failures.too_far,
            s.mean_return,
            s.mean_steps
        )
    };
    let (lv, bv) = (f(l), f(b));
    let rows = [
        "success rate",
        "held-grasp rate",
        "closure reached",
        "lift verdict",
        "timeout/arms/far",
        "mean discounted return",
        "mean actions",
    ];
    let mut t = format!(
        "scenario               {}\n{:<22} {:>16} {:>16}\n",
        l.scenario, "", l.policy, "base"
    );
    for ((name, x), y) in rows.iter().zip(lv.split('|')).zip(bv.split('|')) {
        t.push_str(&format!("{name:<22} {x:>16} {y:>16}\n"));
    }
    t
}

/// `curve.svg`: greedy success and return after each evaluated pass, base beside.
fn write_train_plot(out: &Path, run: &TrainRun, base: &Summary) -> anyhow::Result<()> {
    let pts: Vec<(f64, &Summary)> = run
        .passes
        .iter()
        .filter_map(|p| p.greedy.as_ref().map(|g| (p.pass as f64, g)))
        .collect();
    if pts.len() < 2 {
        return Ok(());
    }
    let series = |f: &dyn Fn(&Summary) -> f64, name: &str| Series {
        name: name.into(),
        points: pts.iter().map(|(x, g)| (*x, f(g))).collect(),
        spread: None,
    };
    let flat = |v: f64| Series {
        name: "base policy".into(),
        points: pts.iter().map(|(x, _)| (*x, v)).collect(),
        spread: None,
    };
    line_chart(
        &out.join("curve_success.svg"),
        &format!(
            "{}: greedy success after each pass (seed {})",
            base.scenario, run.seed
        ),
        "pass",
        "success over the test points (%)",
        &[
            series(&|g| 100.0 * g.success_rate, "learned (greedy)"),
            flat(100.0 * base.success_rate),
        ],
    )?;
    line_chart(
        &out.join("curve_return.svg"),
        &format!(
            "{}: greedy mean return after each pass (seed {})",
            base.scenario, run.seed
        ),
        "pass",
        "mean discounted return",
        &[
            series(&|g| g.mean_return, "learned (greedy)"),
            flat(base.mean_return),
        ],
    )
}
