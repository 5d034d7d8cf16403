//! `experiment thesis`: the simulation experiments of the thesis's Chapter 4, run as
//! batches over both cores, with CSV for every figure, SVG plots and `REPORT.md`.
//!
//! For each reference scenario, training case (single, multiple), tile discretization of
//! Table 4.1 and seed, one learner is trained pass by pass (1..10 passes over its training
//! starts); after every pass all learners are evaluated greedily from the 100 test points
//! in one batch. The base policy is evaluated once. RBF and tile coding are timed per
//! SARSA episode on the single-arm problem over the same grids.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;

use crate::components::Outcome;
use crate::engine::{EpisodeRecord, PolicyKind};
use crate::eval::{evaluate, write_atomic};
use crate::learner::{FeatureKind, Sarsa};
use crate::plot::{line_chart, scatter_chart, Series};
use crate::scenario::{Scenario, TrainingCase};
use crate::systems::Stage;
use crate::train::{case_starts, evaluate_learners, new_learner, train_pass, train_pass_timed};

/// Settings of the thesis experiment.
#[derive(Debug, Clone)]
pub struct ThesisConfig {
    /// Dual-arm scenario file.
    pub dual: PathBuf,
    /// Single-arm scenario file.
    pub single: PathBuf,
    /// Seeds per configuration.
    pub seeds: u64,
    /// Passes (episode counts) 1..=passes.
    pub passes: u32,
    /// Output folder.
    pub out: PathBuf,
    /// Threads.
    pub threads: usize,
}

/// The thesis's problem and learner (§3.2, Figure 2-4): a time-out is a −100 failure
/// state, accumulating traces, ε = 1/t, no prior for the base action, whatever the
/// scenario's `train` defaults are.
fn thesis_problem(mut sc: Scenario) -> Scenario {
    sc.control.timeout = crate::scenario::TimeoutMode::Failure;
    sc.learner.traces = crate::learner::TraceKind::Accumulating;
    sc.learner.epsilon = crate::learner::Epsilon::InverseT;
    sc.learner.default_prior = 0.0;
    sc
}

/// Grid sizes of Table 4.1.
fn grids(sc: &Scenario) -> Vec<usize> {
    if sc.state_dim() > 6 {
        vec![2, 3, 4, 5]
    } else {
        vec![2, 3, 4, 5, 6]
    }
}

fn case_name(c: TrainingCase) -> &'static str {
    c.name()
}

/// One learner's results after each pass.
#[derive(Debug, Clone)]
struct Run {
    case: TrainingCase,
    n: usize,
    seed: u64,
    /// Per pass: (success rate, mean return, cumulative training seconds).
    curve: Vec<(f64, f64, f64)>,
    /// Greedy records after the last pass.
    last: Vec<EpisodeRecord>,
}

fn rate_and_return(records: &[EpisodeRecord]) -> (f64, f64) {
    let n = records.len().max(1) as f64;
    let s = records
        .iter()
        .filter(|r| r.outcome == Outcome::Goal)
        .count() as f64;
    let ret = records.iter().map(|r| r.ret as f64).sum::<f64>();
    (s / n, ret / n)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Threads a pool of `threads` has (0: all cores, or `RAYON_NUM_THREADS`).
fn threads_used(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        rayon::ThreadPoolBuilder::new()
            .build()
            .map_or(1, |p| p.current_num_threads())
    }
}

/// Trains and evaluates every (case, n, seed) learner of one scenario. The learners of
/// one case run as one batch, env i = the i-th (n, seed) pair, so a run's random stream
/// (seed of the pass, stream = env index) depends on its place in the batch, i.e. on
/// `--seeds` too; the same command always repeats exactly.
fn sweep(sc: &Scenario, cfg: &ThesisConfig) -> anyhow::Result<Vec<Run>> {
    let mut runs = Vec::new();
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        let starts = case_starts(sc, case);
        let mut keys = Vec::new();
        let mut learners = Vec::new();
        for &n in &grids(sc) {
            for seed in 0..cfg.seeds {
                let mut spec = sc.learner.clone();
                spec.features = FeatureKind::Tiles;
                spec.tiles = n;
                spec.tilings = 1;
                spec.hash_size = None;
                learners.push(new_learner(sc, &spec)?);
                keys.push((n, seed));
            }
        }
        let lists = vec![starts.clone(); learners.len()];
        let mut curves: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); learners.len()];
        let mut last = Vec::new();
        let mut elapsed = 0.0;
        for pass in 0..cfg.passes {
            let t0 = Instant::now();
            let seed = crate::learner::splitmix64(pass as u64 + 1);
            let (trained, _) = train_pass(sc, learners, &lists, 1, seed, cfg.threads)?;
            // Per-learner training time: the batch's thread time shared out evenly.
            elapsed += t0.elapsed().as_secs_f64() * threads_used(cfg.threads) as f64
                / trained.len() as f64;
            let frozen: Vec<Arc<Sarsa>> = trained.into_iter().map(Arc::new).collect();
            let evals = evaluate_learners(sc, &frozen, sc.test_region.rotation, 0, cfg.threads)?;
            for (i, r) in evals.iter().enumerate() {
                let (s, ret) = rate_and_return(r);
                curves[i].push((s, ret, elapsed));
            }
            last = evals;
            learners = frozen
                .into_iter()
                .map(|a| Arc::try_unwrap(a).expect("evaluation released its learners"))
                .collect();
        }
        for (i, &(n, seed)) in keys.iter().enumerate() {
            runs.push(Run {
                case,
                n,
                seed,
                curve: curves[i].clone(),
                last: last[i].clone(),
            });
        }
    }
    Ok(runs)
}

/// Seconds per SARSA training episode with the given features and grid, single learner:
/// (the whole episode, physics included; the learner's share: action choice + updates).
fn episode_time(
    sc: &Scenario,
    kind: FeatureKind,
    n: usize,
    episodes: u32,
) -> anyhow::Result<(f64, f64)> {
    let mut spec = sc.learner.clone();
    spec.features = kind;
    spec.tiles = n;
    spec.tilings = 1;
    spec.hash_size = None;
    let learner = new_learner(sc, &spec)?;
    let starts = vec![case_starts(sc, TrainingCase::Single)];
    let t0 = Instant::now();
    let (_, rec, times) = train_pass_timed(sc, vec![learner], &starts, episodes, 7, 1)?;
    let n = rec.len().max(1) as f64;
    let learner = times.0[Stage::Act as usize] + times.0[Stage::Learn as usize];
    Ok((t0.elapsed().as_secs_f64() / n, learner.as_secs_f64() / n))
}

/// Runs the whole experiment and writes its files; returns the report's path.
pub fn run_thesis(cfg: &ThesisConfig) -> anyhow::Result<PathBuf> {
    let wall = Instant::now();
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    let mut report = String::new();
    let mut claims = Vec::new();
    writeln!(report, "# wholearm: the thesis's simulation experiments\n")?;
    writeln!(
        report,
        "Produced by `wholearm experiment thesis --seeds {} --out {}`. Tile coding, \
         {} passes, {} seeds per configuration, greedy evaluation over the 100 test points \
         after every pass.\n",
        cfg.seeds,
        cfg.out.display(),
        cfg.passes,
        cfg.seeds
    )?;
    for (label, path) in [("dual", &cfg.dual), ("single", &cfg.single)] {
        let sc = thesis_problem(Scenario::load(path)?);
        let base = evaluate(
            &sc,
            PolicyKind::Base,
            sc.test_region.rotation,
            0,
            1,
            cfg.threads,
        )?;
        let (base_rate, base_ret) = rate_and_return(&base);
        let runs = sweep(&sc, cfg)?;
        scenario_figures(
            &sc,
            label,
            &base,
            &runs,
            cfg,
            &mut report,
            &mut claims,
            base_rate,
            base_ret,
        )?;
    }
    // Fig. 4-1: RBF against tile coding, single-arm.
    let sc = thesis_problem(Scenario::load(&cfg.single)?);
    let mut csv =
        String::from("n,features,tile_seconds_per_episode,rbf_seconds_per_episode,tile_learner_seconds_per_episode,rbf_learner_seconds_per_episode,learner_ratio\n");
    let (mut tiles_s, mut rbf_s, mut tiles_l, mut rbf_l) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &n in &grids(&sc) {
        let (t, tl) = episode_time(&sc, FeatureKind::Tiles, n, 5)?;
        let (r, rl) = episode_time(&sc, FeatureKind::Rbf, n, 1)?;
        writeln!(
            csv,
            "{n},{},{t},{r},{tl},{rl},{}",
            sc.state_dim(),
            rl / tl.max(1e-12)
        )?;
        tiles_s.push((n as f64, t));
        rbf_s.push((n as f64, r));
        tiles_l.push((n as f64, tl));
        rbf_l.push((n as f64, rl));
    }
    write_atomic(&cfg.out.join("fig4-1_rbf_vs_tiles.csv"), csv.as_bytes())?;
    let series = |name: &str, points: &[(f64, f64)]| Series {
        name: name.into(),
        points: points.to_vec(),
        spread: None,
    };
    line_chart(
        &cfg.out.join("fig4-1_rbf_vs_tiles.svg"),
        "Time per SARSA episode, single-arm",
        "grid divisions n",
        "seconds per episode",
        &[
            series("tile coding, whole episode", &tiles_s),
            series("RBF, whole episode", &rbf_s),
            series("tile coding, learner only", &tiles_l),
            series("RBF, learner only", &rbf_l),
        ],
    )?;
    let last = tiles_l.len() - 1;
    let ratio = rbf_l[last].1 / tiles_l[last].1.max(1e-12);
    let first = rbf_l[0].1 / tiles_l[0].1.max(1e-12);
    claims.push(format!(
        "| Tile coding is far cheaper per episode than RBF, the gap growing with n | learner time (action choice + updates) per episode, RBF/tile: {first:.1}× at n = {}, {ratio:.0}× at n = {}; whole episodes with physics: {:.1}× → {:.1}× | {} |",
        tiles_l[0].0,
        tiles_l[last].0,
        rbf_s[0].1 / tiles_s[0].1,
        rbf_s[last].1 / tiles_s[last].1,
        if ratio > 10.0 && ratio > first { "reproduced" } else { "not reproduced" }
    ));
    writeln!(
        report,
        "\n## Claims\n\n| thesis claim | measured | verdict |\n|---|---|---|"
    )?;
    for c in &claims {
        writeln!(report, "{c}")?;
    }
    writeln!(
        report,
        "\nWall time of this run: {:.1} s on {} thread(s).",
        wall.elapsed().as_secs_f64(),
        threads_used(cfg.threads)
    )?;
    let path = cfg.out.join("REPORT.md");
    write_atomic(&path, report.as_bytes())?;
    Ok(path)
}

#[allow(clippy::too_many_arguments)]
fn scenario_figures(
    sc: &Scenario,
    label: &str,
    base: &[EpisodeRecord],
    runs: &[Run],
    cfg: &ThesisConfig,
    report: &mut String,
    claims: &mut Vec<String>,
    base_rate: f64,
    base_ret: f64,
) -> anyhow::Result<()> {
    let out = &cfg.out;
    writeln!(
        report,
        "## {} ({})\n",
        sc.name,
        if label == "dual" {
            "dual-arm"
        } else {
            "single-arm"
        }
    )?;
    writeln!(
        report,
        "Base policy: success {:.0}%, mean discounted return {:.2}.\n",
        100.0 * base_rate,
        base_ret
    )?;
    // Learning curves (Figs 4-5 .. 4-8).
    let mut csv = String::from(
        "case,n,passes,success_mean,success_std,return_mean,return_std,time_mean,time_std\n",
    );
    let mut rate_series = Vec::new();
    let mut ret_series = Vec::new();
    let mut time_series = Vec::new();
    let mut best: Vec<(TrainingCase, usize, f64, f64)> = Vec::new();
    let mut first_gain = Vec::new();
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        for &n in &grids(sc) {
            let sel: Vec<&Run> = runs.iter().filter(|r| r.case == case && r.n == n).collect();
            let (mut pr, mut pe, mut pt) = (Vec::new(), Vec::new(), Vec::new());
            for p in 0..cfg.passes as usize {
                let s: Vec<f64> = sel.iter().map(|r| r.curve[p].0).collect();
                let e: Vec<f64> = sel.iter().map(|r| r.curve[p].1).collect();
                let t: Vec<f64> = sel.iter().map(|r| r.curve[p].2).collect();
                let (sm, ss) = mean_std(&s);
                let (em, es) = mean_std(&e);
                let (tm, ts) = mean_std(&t);
                writeln!(
                    csv,
                    "{},{n},{},{sm},{ss},{em},{es},{tm},{ts}",
                    case_name(case),
                    p + 1
                )?;
                pr.push(((p + 1) as f64, sm, ss));
                pe.push(((p + 1) as f64, em, es));
                pt.push(((p + 1) as f64, tm, ts));
            }
            let last = pr.len() - 1;
            best.push((case, n, pr[last].1, pe[last].1));
            if last > 0 {
                first_gain.push((pe[0].1 - base_ret, pe[last].1 - base_ret));
            }
            let name = format!("{} n={n}", case_name(case));
            let mk = |v: &[(f64, f64, f64)]| Series {
                name: name.clone(),
                points: v.iter().map(|p| (p.0, p.1)).collect(),
                spread: Some(v.iter().map(|p| p.2).collect()),
            };
            rate_series.push(mk(&pr));
            ret_series.push(mk(&pe));
            time_series.push(mk(&pt));
        }
    }
    write_atomic(&out.join(format!("{label}_learning.csv")), csv.as_bytes())?;
    let base_line = |v: f64| Series {
        name: "base".into(),
        points: (1..=cfg.passes).map(|p| (p as f64, v)).collect(),
        spread: None,
    };
    let mut r = rate_series.clone();
    r.push(base_line(base_rate));
    line_chart(
        &out.join(format!("{label}_success.svg")),
        &format!("{}: success rate", sc.name),
        "passes",
        "success rate",
        &r,
    )?;
    let mut e = ret_series.clone();
    e.push(base_line(base_ret));
    line_chart(
        &out.join(format!("{label}_return.svg")),
        &format!("{}: mean discounted return", sc.name),
        "passes",
        "mean discounted return",
        &e,
    )?;
    line_chart(
        &out.join(format!("{label}_time.svg")),
        &format!("{}: learning time", sc.name),
        "passes",
        "seconds (per learner)",
        &time_series,
    )?;
    // Success maps and terminal positions (Figs 4-2 .. 4-4) at the scenario's n, seed 0.
    let n0 = sc.learner.tiles;
    let pick = |case| {
        runs.iter()
            .find(|r| r.case == case && r.n == n0 && r.seed == 0)
    };
    let mut map =
        String::from("policy,point,start_x,start_y,outcome,final_x,final_y,final_theta\n");
    let mut map_series = Vec::new();
    let mut term_series = Vec::new();
    let mut torso_close = Vec::new();
    for (name, recs) in [
        ("base", Some(base)),
        (
            "single",
            pick(TrainingCase::Single).map(|r| r.last.as_slice()),
        ),
        (
            "multiple",
            pick(TrainingCase::Multiple).map(|r| r.last.as_slice()),
        ),
    ] {
        let Some(recs) = recs else { continue };
        for r in recs {
            writeln!(
                map,
                "{name},{},{},{},{},{},{},{}",
                r.env,
                r.start[0],
                r.start[1],
                r.outcome.as_str(),
                r.final_pose[0],
                r.final_pose[1],
                r.final_pose[2]
            )?;
        }
        let goals: Vec<&EpisodeRecord> =
            recs.iter().filter(|r| r.outcome == Outcome::Goal).collect();
        map_series.push(Series {
            name: format!("{name}: success"),
            points: goals
                .iter()
                .map(|r| (r.start[0] as f64, r.start[1] as f64))
                .collect(),
            spread: None,
        });
        term_series.push(Series {
            name: format!("{name}: terminal"),
            points: goals
                .iter()
                .map(|r| (r.final_pose[0] as f64, r.final_pose[1] as f64))
                .collect(),
            spread: None,
        });
        if name != "base" && !goals.is_empty() {
            let moved = goals
                .iter()
                .map(|r| {
                    ((r.final_pose[0] - r.start[0]).powi(2)
                        + (r.final_pose[1] - r.start[1]).powi(2))
                    .sqrt() as f64
                })
                .sum::<f64>()
                / goals.len() as f64;
            let near = goals
                .iter()
                .filter(|r| r.final_pose[1] < r.start[1])
                .count() as f64
                / goals.len() as f64;
            torso_close.push((name, moved, near));
        }
    }
    write_atomic(
        &out.join(format!("{label}_success_map.csv")),
        map.as_bytes(),
    )?;
    scatter_chart(
        &out.join(format!("{label}_success_map.svg")),
        &format!(
            "{}: test points reaching a grasp (n = {n0}, {} passes)",
            sc.name, cfg.passes
        ),
        &map_series,
    )?;
    scatter_chart(
        &out.join(format!("{label}_terminal.svg")),
        &format!("{}: object at the end of successful grasps", sc.name),
        &term_series,
    )?;
    // Table and claims.
    writeln!(
        report,
        "| case | n | success after {} passes | mean return |\n|---|---|---|---|",
        cfg.passes
    )?;
    for (case, n, s, e) in &best {
        writeln!(
            report,
            "| {} | {n} | {:.0}% | {:.2} |",
            case_name(*case),
            100.0 * s,
            e
        )?;
    }
    writeln!(report, "\nFigures: `{label}_success.svg`, `{label}_return.svg`, `{label}_time.svg`, `{label}_success_map.svg`, `{label}_terminal.svg`; data in the CSV files of the same names.\n")?;
    let at = |case| {
        best.iter()
            .filter(|b| b.0 == case)
            .cloned()
            .fold((0.0, f64::MIN, 0), |a, b| {
                if b.3 > a.1 {
                    (b.2, b.3, b.1)
                } else {
                    a
                }
            })
    };
    let (ss, se, sn) = at(TrainingCase::Single);
    let (ms, me, mn) = at(TrainingCase::Multiple);
    let beats = me > base_ret && ms > base_rate;
    claims.push(format!(
        "| {}: learned policies beat the base policy on success and return | base {:.0}% / {:.2}; best multiple (n = {mn}) {:.0}% / {:.2}; best single (n = {sn}) {:.0}% / {:.2} | {} |",
        sc.name, 100.0 * base_rate, base_ret, 100.0 * ms, me, 100.0 * ss, se,
        if beats { "reproduced" } else if me > base_ret { "return only" } else { "not reproduced" }
    ));
    let mean_m: f64 = best
        .iter()
        .filter(|b| b.0 == TrainingCase::Multiple)
        .map(|b| b.3)
        .sum::<f64>();
    let mean_s: f64 = best
        .iter()
        .filter(|b| b.0 == TrainingCase::Single)
        .map(|b| b.3)
        .sum::<f64>();
    claims.push(format!(
        "| {}: multiple training beats single training | mean return over all n after {} passes: multiple {:.2}, single {:.2} | {} |",
        sc.name, cfg.passes,
        mean_m / grids(sc).len() as f64, mean_s / grids(sc).len() as f64,
        if mean_m > mean_s { "reproduced" } else { "not reproduced" }
    ));
    for (name, moved, near) in torso_close {
        claims.push(format!(
            "| {}: successful grasps move the object, mostly towards the torso ({name} training) | mean displacement {:.3} m; {:.0}% end closer to the torso than they started | {} |",
            sc.name, moved, 100.0 * near,
            if moved > 0.02 && near > 0.5 { "reproduced" } else { "not reproduced" }
        ));
    }
    let first_share = first_gain
        .iter()
        .filter(|(f, l)| *l > 0.0 && *f >= 0.5 * l)
        .count();
    claims.push(format!(
        "| {}: most learning happens in the first episode | in {first_share} of {} (case, n) curves the first pass gives ≥ half of the final gain in return over base | {} |",
        sc.name, first_gain.len(),
        if 2 * first_share >= first_gain.len() { "reproduced" } else { "not reproduced" }
    ));
    Ok(())
}

/// Where the default report goes.
pub fn default_out() -> PathBuf {
    Path::new("runs").join("thesis")
}
