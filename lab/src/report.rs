//! Result files of evaluations and training runs: `summary.json`, `episodes.csv`,
//! `curve.csv` and `train_episodes.csv`, each written atomically, and the default names
//! of the folders they go into.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use wholearm::components::touchers_name;
use wholearm::engine::EpisodeRecord;
use wholearm::eval::{write_atomic, Summary};
use wholearm::scenario::scenario_stem;
use wholearm::train::TrainRun;

/// Writes `summary.json` and `episodes.csv` into `dir` (created if needed); each file
/// is written to a temporary name and renamed into place. The last eight columns of
/// `episodes.csv` are a goal's grasp quality ε, its hold test (`holds` true/false, the
/// worst displacement in m and turn in rad, the run that broke a threshold: 1-based,
/// directions then torque +, −; 0 when it held) and its lift verdict (`lifts`, the
/// share of the weight the contacts' friction carries, how far the squeeze moved the
/// object in m), empty for other episodes.
pub fn write_results(
    dir: &Path,
    summary: &Summary,
    records: &[EpisodeRecord],
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let json = serde_json::to_string_pretty(summary)?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    let mut csv = Vec::with_capacity(128 * records.len());
    writeln!(
        csv,
        "point,start_x,start_y,start_theta,outcome,return,steps,final_x,final_y,final_theta,touchers,epsilon,holds,hold_displacement,hold_rotation,hold_failed_run,lifts,lift,squeeze_shift"
    )?;
    // Goal-state columns: empty for an episode without a value (not a goal, or the
    // hold test off).
    let cell = |v: Option<String>| v.unwrap_or_default();
    for r in records {
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.env,
            r.start[0],
            r.start[1],
            r.start[2],
            r.outcome.as_str(),
            r.ret,
            r.steps,
            r.final_pose[0],
            r.final_pose[1],
            r.final_pose[2],
            touchers_name(r.touchers),
            cell(r.epsilon.map(|e| e.to_string())),
            cell(r.hold.map(|h| h.holds.to_string())),
            cell(r.hold.map(|h| h.displacement.to_string())),
            cell(r.hold.map(|h| h.rotation.to_string())),
            cell(r.hold.map(|h| h.failed_run.to_string())),
            cell(r.hold.map(|h| h.lifts.to_string())),
            cell(r.hold.map(|h| h.lift.to_string())),
            cell(r.hold.map(|h| h.squeeze_shift.to_string())),
        )?;
    }
    write_atomic(&dir.join("episodes.csv"), &csv)?;
    Ok(())
}

/// Writes a run's per-pass curve (`curve.csv`: training episodes' success and return,
/// training time and env-steps so far, and the greedy evaluation where one was made) and its training episodes
/// (`train_episodes.csv`) into `dir`.
pub fn write_curve(dir: &Path, run: &TrainRun) -> anyhow::Result<()> {
    let mut csv = String::from(
        "pass,episodes,train_success,train_return,train_secs,env_steps,greedy_success,greedy_return,greedy_timeout,greedy_arms_touch,greedy_too_far\n",
    );
    let mut env_steps = 0;
    for p in &run.passes {
        env_steps += p.env_steps;
        csv.push_str(&format!(
            "{},{},{},{},{},{env_steps}",
            p.pass, p.episodes, p.train_success, p.train_return, p.train_secs
        ));
        match &p.greedy {
            Some(g) => csv.push_str(&format!(
                ",{},{},{},{},{}\n",
                g.success_rate,
                g.mean_return,
                g.failures.timeout,
                g.failures.arms_touch,
                g.failures.too_far
            )),
            None => csv.push_str(",,,,,\n"),
        }
    }
    write_atomic(&dir.join("curve.csv"), csv.as_bytes())?;
    let mut eps =
        String::from("episode,pass,start_x,start_y,start_theta,outcome,return,steps,env_steps\n");
    for (i, (pass, r)) in run.episodes.iter().enumerate() {
        eps.push_str(&format!(
            "{i},{pass},{},{},{},{},{},{},{}\n",
            r.start[0],
            r.start[1],
            r.start[2],
            r.outcome.as_str(),
            r.ret,
            r.steps,
            r.env_steps
        ));
    }
    write_atomic(&dir.join("train_episodes.csv"), eps.as_bytes())
}

/// The name of a saved policy in reports and folder names: its folder's name (with the
/// sweep folder before a `seed-N` folder), or the file's stem when it has no folder.
pub fn saved_policy_label(policy: &Path) -> String {
    let name = |p: Option<&Path>| {
        p.and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().into_owned())
    };
    let parent = policy.parent().filter(|p| !p.as_os_str().is_empty());
    match name(parent) {
        Some(dir) if dir.starts_with("seed-") => match name(parent.and_then(Path::parent)) {
            Some(sweep) => format!("{sweep}-{dir}"),
            None => dir,
        },
        Some(dir) => dir,
        None => name(Some(policy))
            .map(|f| f.trim_end_matches(".bin").to_string())
            .unwrap_or_else(|| "learned".into()),
    }
}

/// Default output folder of `eval`: `runs/<scenario>-<policy>` for the fixed policies
/// (`runs/dual_arm_large_box-base`); for a saved policy `runs/<policy>-eval`, or
/// `runs/<policy>-eval-<scenario>` when the policy's name does not start with the
/// scenario's (`runs/dual_arm_large_box-train-multiple-eval`).
pub fn default_eval_out(scenario: &Path, policy: &str, saved: bool) -> PathBuf {
    let stem = scenario_stem(scenario);
    let name = if !saved {
        format!("{stem}-{policy}")
    } else if policy == stem || policy.starts_with(&format!("{stem}-")) {
        format!("{policy}-eval")
    } else {
        format!("{policy}-eval-{stem}")
    };
    PathBuf::from("runs").join(name)
}
