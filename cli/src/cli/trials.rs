//! `wholearm trials`: the thesis's robot trials (Tables 4.2, 4.3) in simulation, for
//! one policy or every seed's policy of a sweep.

mod seeds;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use clap::Args;

use wholearm::engine::EXACT_ENVS_PER_WORLD;
use wholearm::eval::write_atomic;
use wholearm::scenario::{NoiseSpec, Scenario};
use wholearm::trials::{run_trials, TrialFile, TrialPolicy, TrialResult};

use super::{
    apply_noise, check_envs_per_world, load, outln, prepare_out_dir, ScenarioArg, StreamSeedArg,
    ThreadsArg,
};
use seeds::{folder_policies, FolderPolicies, SeedRun, SeedsSummary};

/// `trials` arguments.
#[derive(Args, Debug)]
#[command(
    after_help = "Each trial's start pose runs once with the noise off (the \
    simulator's verdict) and --repeats times with noise (success probability, hold rate, \
    mean ε), printed beside the thesis's columns: what its simulator said and whether the \
    PR2 lifted the object. The bundled trial files (scenarios/trials/) explain how the \
    thesis's units were read. With a sweep's folder as --policy, every seed's policy runs \
    the trials on the same random streams (OUT/seed-N/trials.csv, trials.json) and \
    trials_seeds.csv/.json give each trial's noiseless goals as k of n seeds and P(goal) \
    and hold rate as mean ± 95 % CI over seeds."
)]
pub struct TrialsArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Policy: `base`, a saved policy file (`policy.bin` of `train`), a folder holding
    /// `policy.bin`, or a sweep's folder (every `seed-N/policy.bin`).
    #[arg(long, default_value = "base")]
    pub policy: String,
    /// Trial file (default: scenarios/trials/<scenario file name>).
    #[arg(long)]
    pub trials: Option<PathBuf>,
    /// Noise of the repeats: a noise file or `off` (default
    /// scenarios/noise/moderate.ron, or the scenario's own section if it has one).
    #[arg(long, value_name = "FILE|off")]
    pub noise: Option<String>,
    /// Noisy repeats per trial.
    #[arg(long, default_value_t = 20)]
    pub repeats: usize,
    /// Move every pose by the offset from the file's `thesis_center` to the scenario's
    /// test-region centre.
    #[arg(long)]
    pub relative: bool,
    #[command(flatten)]
    pub streams: StreamSeedArg,
    /// Output folder for trials.csv and trials.json, or with a sweep's policies
    /// seed-N/trials.csv, trials.json and trials_seeds.csv, .json (default
    /// runs/<scenario>-trials/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Environments per physics world.
    #[arg(long, default_value_t = EXACT_ENVS_PER_WORLD)]
    pub envs_per_world: usize,
    #[command(flatten)]
    pub workers: ThreadsArg,
}

/// `wholearm trials`.
pub fn trials(a: TrialsArgs) -> anyhow::Result<()> {
    let sc = load(&a.scenario.path)?;
    a.workers.check()?;
    check_envs_per_world(a.envs_per_world)?;
    anyhow::ensure!(
        (1..=1000).contains(&a.repeats),
        "--repeats {}: 1 to 1000",
        a.repeats
    );
    let stem = a
        .scenario
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let trial_path = a
        .trials
        .clone()
        .unwrap_or_else(|| Path::new("scenarios/trials").join(&stem));
    let file = TrialFile::load(&trial_path)?;
    let noise: NoiseSpec = match a.noise.as_deref() {
        Some(n) => apply_noise(&sc, n, &a.scenario.path)?.noise,
        None if !sc.noise.is_off() => sc.noise.clone(),
        None => apply_noise(&sc, "scenarios/noise/moderate.ron", &a.scenario.path)?.noise,
    };
    let (policy, name) = match resolve_policy(&a.policy)? {
        Resolved::Base => (TrialPolicy::Base, a.policy.clone()),
        Resolved::File(f) => (
            TrialPolicy::Learner(Arc::new(wholearm::train::load_policy(&f, &sc)?)),
            f.display().to_string(),
        ),
        Resolved::Seeds(files) => {
            // Every file is read and checked against the scenario before any trial runs.
            for (_, f) in &files {
                wholearm::train::load_policy(f, &sc)?;
            }
            let out = out_dir(&a);
            prepare_out_dir(&out)?;
            return trials_seeds(&a, &sc, &noise, &file, &files, &out);
        }
    };
    let out = out_dir(&a);
    prepare_out_dir(&out)?;
    let results = run_with(&a, &sc, &noise, &policy, &file)?;
    write_results(&out, &results)?;
    outln!(
        "{}: {} trials, policy {}, {} noisy repeats each",
        file.task,
        results.len(),
        name,
        a.repeats
    )?;
    outln!("{}", table(&results))?;
    outln!("wrote                  {}", out.display())?;
    Ok(())
}

/// The output folder: `--out` or runs/<scenario>-trials/.
fn out_dir(a: &TrialsArgs) -> PathBuf {
    a.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "{}-trials",
            a.scenario
                .path
                .file_stem()
                .map(|s| s.to_string_lossy())
                .unwrap_or_default()
        ))
    })
}

/// What `--policy` names.
enum Resolved {
    /// `base`.
    Base,
    /// One saved policy file.
    File(PathBuf),
    /// A sweep's policies, by seed.
    Seeds(Vec<(u64, PathBuf)>),
}

/// Reads `--policy`: `base`, a file, a folder holding `policy.bin`, or a folder holding
/// `seed-N/policy.bin`.
fn resolve_policy(name: &str) -> anyhow::Result<Resolved> {
    if name == "base" {
        return Ok(Resolved::Base);
    }
    let path = Path::new(name);
    anyhow::ensure!(
        path.exists(),
        "--policy {name}: no such file or folder (expected `base`, a saved policy file, or a \
         folder holding policy.bin, as `train` writes, or seed-N/policy.bin, as `sweep` writes)"
    );
    if !path.is_dir() {
        return Ok(Resolved::File(path.to_path_buf()));
    }
    Ok(match folder_policies(path)? {
        FolderPolicies::One(f) => Resolved::File(f),
        FolderPolicies::Seeds(files) => Resolved::Seeds(files),
    })
}

/// `trials` over a sweep's policies: `run_trials` per seed on the same random streams,
/// each seed's files in OUT/seed-N/, and the summary over seeds.
fn trials_seeds(
    a: &TrialsArgs,
    sc: &wholearm::scenario::Scenario,
    noise: &NoiseSpec,
    file: &TrialFile,
    files: &[(u64, PathBuf)],
    out: &Path,
) -> anyhow::Result<()> {
    let mut runs = Vec::with_capacity(files.len());
    for (seed, f) in files {
        let policy = TrialPolicy::Learner(Arc::new(wholearm::train::load_policy(f, sc)?));
        let results = run_with(a, sc, noise, &policy, file)?;
        let dir = out.join(format!("seed-{seed}"));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
        // Written as each seed ends: a later failure keeps them.
        write_results(&dir, &results)?;
        runs.push(SeedRun {
            seed: *seed,
            results,
        });
    }
    let summary = SeedsSummary::of(
        &file.task,
        &a.policy,
        a.repeats,
        a.streams.seed,
        a.relative,
        &runs,
    )?;
    write_atomic(&out.join("trials_seeds.csv"), summary.csv().as_bytes())?;
    write_atomic(
        &out.join("trials_seeds.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    outln!(
        "{}: {} trials, the policies of {} seeds in {} ({}), {} noisy repeats each on the same random streams (--seed {})",
        file.task,
        summary.trials.len(),
        files.len(),
        a.policy,
        seed_list(&summary.seeds),
        a.repeats,
        a.streams.seed
    )?;
    outln!("{}", summary.table())?;
    outln!("wrote                  {}", out.display())?;
    Ok(())
}

/// `0, 1, 2` (the first and last few of a long list).
fn seed_list(seeds: &[u64]) -> String {
    let show = |s: &[u64]| {
        s.iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    if seeds.len() <= 8 {
        format!("seeds {}", show(seeds))
    } else {
        format!(
            "seeds {}, …, {}",
            show(&seeds[..4]),
            show(&seeds[seeds.len() - 2..])
        )
    }
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

/// The thesis's table with the simulation's columns beside it.
pub fn table(results: &[TrialResult]) -> String {
    let mut s = String::from(
        "trial  start (m, m, rad)           sim, no noise   P(goal) noise   hold rate   mean ε  | thesis sim   PR2 lifted\n",
    );
    let (mut sim, mut thesis_sim, mut real, mut p_sum, mut h_sum, mut n) = (0, 0, 0, 0.0, 0.0, 0);
    let mut agree = [0usize; 4]; // (goal & lifted, goal & dropped, no goal & lifted, neither)
    for r in results {
        let t = &r.trial;
        let verdict = match (&r.refused, &r.nominal) {
            (Some(_), _) => "refused".to_string(),
            (None, Some(rec)) => rec.outcome.as_str().to_string(),
            (None, None) => "-".to_string(),
        };
        s.push_str(&format!(
            "{:>5}  ({:>6.3}, {:>6.3}, {:>5.3})   {:<14}  {:>13.2}   {:>9.2}   {:>6}  | {:<10}   {}\n",
            t.trial,
            r.start[0],
            r.start[1],
            r.start[2],
            verdict,
            r.success_probability,
            r.hold_rate,
            r.mean_epsilon.map_or("-".into(), |e| format!("{e:.3}")),
            yes(t.simulated),
            yes(t.real),
        ));
        if let Some(g) = r.simulated() {
            sim += g as usize;
            n += 1;
            p_sum += r.success_probability;
            h_sum += r.hold_rate;
            agree[match (g, t.real) {
                (true, true) => 0,
                (true, false) => 1,
                (false, true) => 2,
                (false, false) => 3,
            }] += 1;
        }
        thesis_sim += t.simulated as usize;
        real += t.real as usize;
    }
    let nf = n.max(1) as f64;
    s.push_str(&format!(
        "total  {:<26}  {:<14}  {:>13.2}   {:>9.2}           | {:<10}   {}\n",
        format!("{n} run of {}", results.len()),
        format!("{sim} goals"),
        p_sum / nf,
        h_sum / nf,
        thesis_sim,
        real
    ));
    s.push_str(&format!(
        "this simulator against the PR2: goal and lifted {}, goal but dropped {}, no goal but lifted {}, neither {}",
        agree[0], agree[1], agree[2], agree[3]
    ));
    s
}

/// One policy's trials with the command's repeats, offset, seed, packing and threads.
fn run_with(
    a: &TrialsArgs,
    sc: &Scenario,
    noise: &NoiseSpec,
    policy: &TrialPolicy,
    file: &TrialFile,
) -> anyhow::Result<Vec<TrialResult>> {
    run_trials(
        sc,
        noise,
        policy,
        file,
        a.repeats,
        a.relative,
        a.streams.seed,
        a.envs_per_world,
        a.workers.threads,
    )
}

/// `trials.csv` and `trials.json` of one policy's trials into `dir`.
fn write_results(dir: &Path, results: &[TrialResult]) -> anyhow::Result<()> {
    write_atomic(&dir.join("trials.csv"), trials_csv(results).as_bytes())?;
    write_atomic(
        &dir.join("trials.json"),
        serde_json::to_string_pretty(results)?.as_bytes(),
    )?;
    Ok(())
}

/// `trials.csv`: one row per trial.
fn trials_csv(results: &[TrialResult]) -> String {
    let mut s = String::from(
        "trial,x,y,theta,refused,outcome,success_probability,hold_rate,mean_epsilon,repeats,thesis_simulated,thesis_real\n",
    );
    for r in results {
        s.push_str(&format!(
            "{},{},{},{},{},{},{:.4},{:.4},{},{},{},{}\n",
            r.trial.trial,
            r.start[0],
            r.start[1],
            r.start[2],
            r.refused.as_deref().unwrap_or("").replace(',', ";"),
            r.nominal.as_ref().map_or("", |n| n.outcome.as_str()),
            r.success_probability,
            r.hold_rate,
            r.mean_epsilon.map_or(String::new(), |e| format!("{e:.5}")),
            r.repeats,
            r.trial.simulated,
            r.trial.real
        ));
    }
    s
}
