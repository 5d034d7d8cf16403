//! `wholearm eval`: one episode of a policy from every test point.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use clap::Args;

use wholearm::engine::EXACT_ENVS_PER_WORLD;
use wholearm::eval::{evaluate_packed, Summary, BASE_POLICY};
use wholearm::train::evaluate_learners_packed;
use wholearm_cli::report::{default_eval_out, saved_policy_label, write_results};

use super::{
    check_envs_per_world, check_threads, exactness_note, fixed_policy, load, out, outln,
    parse_seed, prepare_out_dir, saved_policy,
};

/// `eval` arguments.
#[derive(Args, Debug)]
#[command(after_help = format!("The `base` policy: {BASE_POLICY}."))]
pub struct EvalArgs {
    /// Scenario file (.ron).
    pub scenario: PathBuf,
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
    /// Seed of the random streams (a non-negative integer).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    pub seed: u64,
    /// Environments per physics world (default 16, the most at which every test point runs
    /// bit for bit as alone, so results equal K = 1's; larger K couples test points and
    /// says so).
    #[arg(long, default_value_t = EXACT_ENVS_PER_WORLD)]
    pub envs_per_world: usize,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `wholearm eval`.
pub fn eval(a: EvalArgs) -> anyhow::Result<()> {
    let mut sc = load(&a.scenario)?;
    check_threads(a.threads)?;
    check_envs_per_world(a.envs_per_world)?;
    if let Some(r) = a.rotation {
        anyhow::ensure!(
            r.is_finite(),
            "--rotation {r}: must be a finite angle (rad)"
        );
        // The same checks as the rotation in the file: every start clear of the robot.
        sc.test_region.rotation = r;
        sc.validate().map_err(|(field, reason)| {
            anyhow::anyhow!(
                "{}: --rotation {r}: field `{field}`: {reason}",
                a.scenario.display()
            )
        })?;
    }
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
        .unwrap_or_else(|| default_eval_out(&a.scenario, &label, saved.is_ok()));
    prepare_out_dir(&out)?;
    let t0 = Instant::now();
    let (records, k) = match saved {
        Err(policy) => evaluate_packed(&sc, policy, rotation, a.seed, a.envs_per_world, a.threads)?,
        Ok((learner, _)) => {
            let (mut r, k) = evaluate_learners_packed(
                &sc,
                &[learner],
                rotation,
                a.seed,
                a.envs_per_world,
                a.threads,
            )?;
            (r.remove(0), k)
        }
    };
    let wall = t0.elapsed();
    let summary = Summary::from_records(&sc.name, &label, &records, rotation, a.seed, k);
    if let Some(note) = exactness_note(k) {
        eprintln!("{note}");
    }
    write_results(&out, &summary, &records)?;
    out!("{}", summary.table())?;
    if a.policy == "base" {
        outln!("base policy            {BASE_POLICY}")?;
    }
    outln!("wall time              {:.3} s", wall.as_secs_f64())?;
    outln!("wrote                  {}", out.display())?;
    Ok(())
}
