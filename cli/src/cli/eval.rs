//! `wholearm eval`: one episode of a policy from every test point.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;

use wholearm::engine::EXACT_ENVS_PER_WORLD;
use wholearm::eval::{write_atomic, Evaluation, Summary, BASE_POLICY};
use wholearm_cli::report::{default_eval_out, saved_policy_label, write_results};

use super::{
    apply_noise, check_envs_per_world, exactness_note, fixed_policy, load, out, outln,
    prepare_out_dir, saved_policy, set_rotation, NoiseArg, ScenarioArg, StreamSeedArg, ThreadsArg,
};

/// `eval` arguments.
#[derive(Args, Debug)]
#[command(after_help = format!("The `base` policy: {BASE_POLICY}."))]
pub struct EvalArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Policy: `base` (action 0 at every decision: every driven joint +Δ), `random`,
    /// or a saved policy file (`policy.bin` of `train`).
    #[arg(long, default_value = "base")]
    pub policy: String,
    /// Object rotation at every test point, rad (default: the scenario's). Checked like
    /// the file's: every test point clear of the robot.
    #[arg(long, allow_negative_numbers = true)]
    pub rotation: Option<f32>,
    /// Output folder (default: runs/SCENARIO-POLICY/; for a saved policy
    /// runs/POLICY_FOLDER-eval/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub streams: StreamSeedArg,
    /// Environments per physics world (default 16, the most at which every test point runs
    /// bit for bit as alone, so results equal K = 1's; larger K couples test points and
    /// says so).
    #[arg(long, default_value_t = EXACT_ENVS_PER_WORLD)]
    pub envs_per_world: usize,
    #[command(flatten)]
    pub workers: ThreadsArg,
    #[command(flatten)]
    pub uncertainty: NoiseArg,
    /// Run every test point R times (each repeat its own random stream: with noise, its
    /// own draws) and write each point's success and hold probability to `points.csv`.
    #[arg(long, default_value_t = 1)]
    pub repeats: usize,
}

/// `wholearm eval`.
pub fn eval(a: EvalArgs) -> anyhow::Result<()> {
    let mut sc = load(&a.scenario.path)?;
    a.workers.check()?;
    check_envs_per_world(a.envs_per_world)?;
    if let Some(r) = a.rotation {
        set_rotation(&mut sc, r, &a.scenario.path)?;
    }
    if let Some(n) = &a.uncertainty.noise {
        sc = apply_noise(&sc, n, &a.scenario.path)?;
    }
    anyhow::ensure!(
        (1..=MAX_REPEATS).contains(&a.repeats),
        "--repeats {}: 1 to {MAX_REPEATS}",
        a.repeats
    );
    let rotation = sc.test_region.rotation;
    // The policy, and where the results go, are settled before anything runs.
    let saved = match fixed_policy(&a.policy) {
        Ok(policy) => Err(policy),
        Err(_) => {
            let path = Path::new(&a.policy);
            Ok((
                Arc::new(saved_policy(&a.policy, &sc)?),
                saved_policy_label(path),
            ))
        }
    };
    let label = match &saved {
        Ok((_, label)) => label.clone(),
        Err(_) => a.policy.clone(),
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_eval_out(&a.scenario.path, &label, saved.is_ok()));
    prepare_out_dir(&out)?;
    let t0 = Instant::now();
    let (records, k) = match saved {
        Err(policy) => Evaluation::new(&sc)
            .rotation(rotation)
            .seed(a.streams.seed)
            .envs_per_world(a.envs_per_world)
            .threads(a.workers.threads)
            .repeats(a.repeats)
            .run(policy)
            .map(|e| (e.records, e.k))?,
        Ok((learner, _)) => {
            let (mut r, k) = Evaluation::new(&sc)
                .rotation(rotation)
                .seed(a.streams.seed)
                .envs_per_world(a.envs_per_world)
                .threads(a.workers.threads)
                .repeats(a.repeats)
                .learners(&[learner])
                .map(|e| (e.records, e.k))?;
            (r.remove(0), k)
        }
    };
    let wall = t0.elapsed();
    let summary = Summary::from_records(&sc.name, &label, &records, rotation, a.streams.seed, k);
    if let Some(note) = exactness_note(k) {
        eprintln!("{note}");
    }
    write_results(&out, &summary, &records)?;
    let points = sc.test_region.grid * sc.test_region.grid;
    if a.repeats > 1 {
        let per_point = point_rates(&records, points);
        write_atomic(
            &out.join("points.csv"),
            points_csv(&sc, &per_point).as_bytes(),
        )?;
        let p: Vec<f64> = per_point.iter().map(|r| r.success()).collect();
        let sure = p.iter().filter(|&&x| x == 1.0).count();
        let never = p.iter().filter(|&&x| x == 0.0).count();
        outln!(
            "per test point ({} repeats): success probability mean {:.3}, min {:.3}; {sure} points always, {never} never, {} sometimes",
            a.repeats,
            p.iter().sum::<f64>() / p.len().max(1) as f64,
            p.iter().copied().fold(1.0, f64::min),
            p.len() - sure - never
        )?;
    }
    if !sc.noise.is_off() {
        outln!(
            "noise                  on (the scenario's noise section; --noise off turns it off)"
        )?;
    }
    out!("{}", summary.table())?;
    if a.policy == "base" {
        outln!("base policy            {BASE_POLICY}")?;
    }
    outln!("wall time              {:.3} s", wall.as_secs_f64())?;
    outln!("wrote                  {}", out.display())?;
    Ok(())
}

/// Most repeats of an evaluation.
pub const MAX_REPEATS: usize = 1000;

/// One test point's results over its repeats.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PointRate {
    /// Episodes run from the point.
    pub episodes: u32,
    /// Of them, goals.
    pub goals: u32,
    /// Of them, goals whose grasp held.
    pub holds: u32,
}

impl PointRate {
    /// Share of the point's episodes that reached the goal.
    pub fn success(&self) -> f64 {
        f64::from(self.goals) / f64::from(self.episodes.max(1))
    }

    /// Share of the point's episodes whose goal held.
    pub fn hold(&self) -> f64 {
        f64::from(self.holds) / f64::from(self.episodes.max(1))
    }
}

/// The results of each of `points` test points over repeated `records` (env r·N + i is
/// point i).
pub fn point_rates(records: &[wholearm::engine::EpisodeRecord], points: usize) -> Vec<PointRate> {
    let mut out = vec![PointRate::default(); points];
    for r in records {
        let p = &mut out[r.env as usize % points];
        p.episodes += 1;
        if r.outcome == wholearm::components::Outcome::Goal {
            p.goals += 1;
            p.holds += r.hold.is_some_and(|h| h.holds) as u32;
        }
    }
    out
}

/// `points.csv`: per test point its position, episodes, success and hold probability.
fn points_csv(sc: &wholearm::scenario::Scenario, rates: &[PointRate]) -> String {
    let mut s =
        String::from("point,x,y,episodes,goals,success_probability,holds,hold_probability\n");
    for (i, (r, p)) in rates.iter().zip(sc.test_region.points()).enumerate() {
        s.push_str(&format!(
            "{i},{},{},{},{},{:.4},{},{:.4}\n",
            p[0],
            p[1],
            r.episodes,
            r.goals,
            r.success(),
            r.holds,
            r.hold()
        ));
    }
    s
}
