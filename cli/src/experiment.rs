//! `experiment thesis`: the simulation experiments of the thesis's Chapter 4, second
//! edition — every figure over many seeds with 95 % confidence intervals, paired tests
//! for the comparisons, two learner configurations side by side, CSV for every figure,
//! SVG plots and `REPORT.md`.
//!
//! Per reference scenario (dual-arm large box, single-arm small box):
//!
//! * **thesis** configuration (§3.2, Figure 2-4): one tiling of n divisions for every n
//!   of Table 4.1, accumulating traces, ε = 1/t, time-outs as −100 failure states, no
//!   prior; the single and the multiple training case; 1..P passes, the greedy policy
//!   evaluated over the test points after every pass;
//! * **wholearm** configuration: the scenario's own `train` defaults (region case,
//!   offset tilings, base-action prior), evaluated after every tenth of its passes.
//!
//! Every (configuration, case, n, seed) run is `wholearm train` of that seed
//! ([`wholearm::train::train_seeds`]): its figures do not depend on the other runs (the
//! seeds train in lockstep, one batch per pass, every env bit for bit as alone), and its
//! learning time is the batch's training time divided by the seeds. Rotated tests (0, π/4, π/2) use the policies
//! trained at rotation 0, on both reference scenarios and on the long rectangle.

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;

use crate::plot::{
    line_chart_with, outcome_panels, terminal_poses, ChartOpts, Mark, OutcomePanel, Scene, Series,
};
use crate::stats::{Estimate, SignTest};
use wholearm::components::{Outcome, TORSO_BIT};
use wholearm::engine::EpisodeRecord;
use wholearm::eval::{evaluate_base, write_atomic, Summary};
use wholearm::learner::{Epsilon, FeatureKind, TraceKind};
use wholearm::scenario::{Scenario, TimeoutMode, TrainingCase};
use wholearm::systems::Stage;
use wholearm::train::{
    case_starts, new_learner, train_pass_timed, train_seeds, TrainOptions, TrainRun,
};

/// Object rotations of the rotated test, rad (the thesis's Tables 4.2/4.3).
pub const ROTATIONS: [f32; 3] = [0.0, FRAC_PI_4, FRAC_PI_2];

/// Settings of the thesis experiment.
#[derive(Debug, Clone)]
pub struct ThesisConfig {
    /// Dual-arm scenario file.
    pub dual: PathBuf,
    /// Single-arm scenario file.
    pub single: PathBuf,
    /// Scenario of the extra rotated test (the long rectangle: a square's π/2 is its 0).
    pub long_rectangle: PathBuf,
    /// Seeds per configuration (0..seeds).
    pub seeds: u64,
    /// Passes (episode counts 1..=passes) of the thesis configuration.
    pub passes: u32,
    /// Passes of the wholearm configuration (default: the scenario's `learner.episodes`).
    pub wholearm_passes: Option<usize>,
    /// Tile grids of the thesis configuration (default: every n of Table 4.1).
    pub grids: Option<Vec<usize>>,
    /// Test grid points per side (default: the scenario's; smaller for quick runs).
    pub test_grid: Option<usize>,
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// Most envs per physics world ([`wholearm::train::TrainOptions::envs_per_world`]).
    pub envs_per_world: usize,
}

impl ThesisConfig {
    /// The defaults: bundled scenarios, 20 seeds, 10 passes, every grid, `runs/thesis/`.
    pub fn new() -> ThesisConfig {
        ThesisConfig {
            dual: PathBuf::from("scenarios/dual_arm_large_box.ron"),
            single: PathBuf::from("scenarios/single_arm_small_box.ron"),
            long_rectangle: PathBuf::from("scenarios/dual_arm_long_rectangle.ron"),
            seeds: 20,
            passes: 10,
            wholearm_passes: None,
            grids: None,
            test_grid: None,
            out: default_out(),
            threads: 0,
            envs_per_world: wholearm::engine::EXACT_ENVS_PER_WORLD,
        }
    }

    /// The command line that reproduces this configuration, every option written out.
    pub fn command(&self) -> String {
        let mut c = format!(
            "wholearm experiment thesis --seeds {} --passes {} --dual {} --single {} --long-rectangle {} --out {}",
            self.seeds,
            self.passes,
            self.dual.display(),
            self.single.display(),
            self.long_rectangle.display(),
            self.out.display()
        );
        if let Some(p) = self.wholearm_passes {
            write!(c, " --wholearm-passes {p}").ok();
        }
        if let Some(g) = &self.grids {
            let g: Vec<String> = g.iter().map(|n| n.to_string()).collect();
            write!(c, " --grids {}", g.join(",")).ok();
        }
        if let Some(g) = self.test_grid {
            write!(c, " --test-grid {g}").ok();
        }
        if self.envs_per_world != wholearm::engine::EXACT_ENVS_PER_WORLD {
            write!(c, " --envs-per-world {}", self.envs_per_world).ok();
        }
        c
    }
}

impl Default for ThesisConfig {
    fn default() -> Self {
        Self::new()
    }
}

/// Where the default report goes.
pub fn default_out() -> PathBuf {
    Path::new("runs").join("thesis")
}

/// Which learner configuration a group of runs used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Config {
    Thesis,
    Wholearm,
}

impl Config {
    fn name(self) -> &'static str {
        match self {
            Config::Thesis => "thesis",
            Config::Wholearm => "wholearm",
        }
    }
}

/// One evaluated pass over every seed: pass, successes, returns, cumulative train secs.
type CurvePoint = (usize, Vec<f64>, Vec<f64>, Vec<f64>);

/// The runs of one (configuration, case, n) over every seed.
struct Group {
    config: Config,
    case: TrainingCase,
    n: usize,
    tilings: usize,
    runs: Vec<TrainRun>,
}

impl Group {
    fn label(&self) -> String {
        match self.config {
            Config::Thesis => format!("thesis {} n={}", self.case.name(), self.n),
            Config::Wholearm => format!(
                "wholearm {} n={}×{}",
                self.case.name(),
                self.n,
                self.tilings
            ),
        }
    }
    fn final_success(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.summary.success_rate).collect()
    }
    fn final_return(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.summary.mean_return).collect()
    }
    /// Per evaluated pass: (pass, successes over seeds, returns, cumulative train secs).
    fn curve(&self) -> Vec<CurvePoint> {
        let Some(first) = self.runs.first() else {
            return Vec::new();
        };
        (0..first.passes.len())
            .filter(|&p| self.runs.iter().all(|r| r.passes[p].greedy.is_some()))
            .map(|p| {
                let g = |f: &dyn Fn(&Summary) -> f64| -> Vec<f64> {
                    self.runs
                        .iter()
                        .filter_map(|r| r.passes[p].greedy.as_ref().map(f))
                        .collect()
                };
                (
                    first.passes[p].pass,
                    g(&|s| s.success_rate),
                    g(&|s| s.mean_return),
                    self.runs.iter().map(|r| r.passes[p].train_secs).collect(),
                )
            })
            .collect()
    }
}

/// The thesis's problem and learner (§3.2, Figure 2-4): its reward table (Eq. 3.1: no ε
/// bonus, −0.25 and −0.5 for two and one contacts), a time-out is a −100 failure state,
/// accumulating traces, ε = 1/t, the Dabney–Barto step size from α = 1, no prior for the
/// base action, whatever the scenario's `train` defaults are.
fn thesis_problem(mut sc: Scenario) -> Scenario {
    sc.rewards = wholearm::scenario::RewardSpec::default();
    sc.control.timeout = TimeoutMode::Failure;
    sc.learner.alpha = 1.0;
    sc.learner.adaptive_step = true;
    sc.learner.traces = TraceKind::Accumulating;
    sc.learner.epsilon = Epsilon::InverseT;
    sc.learner.default_prior = 0.0;
    sc.learner.features = FeatureKind::Tiles;
    sc.learner.tilings = 1;
    sc.learner.hash_size = None;
    // The thesis's learner is sequential: one env, its episodes one after another.
    sc.learner.envs = 1;
    sc
}

/// Grid sizes of Table 4.1.
fn table_grids(sc: &Scenario) -> Vec<usize> {
    if sc.state_dim() > 6 {
        vec![2, 3, 4, 5]
    } else {
        vec![2, 3, 4, 5, 6]
    }
}

/// Loads a scenario with the experiment's test-grid override, the hold test off: the
/// experiment reports what the thesis did (success, failure modes, return), and the
/// hold test of every goal of its final evaluations (13–15 ms each) cost 49 s of the
/// 20-seed run's 1504 s for figures no table shows (`eval` and `trials` report
/// holding).
fn load(path: &Path, cfg: &ThesisConfig) -> anyhow::Result<Scenario> {
    let mut sc = Scenario::load(path)?;
    if let Some(g) = cfg.test_grid {
        sc.test_region.grid = g;
    }
    sc.hold.enabled = false;
    Ok(sc)
}

/// The grid whose runs draw the maps and the rotated test: the scenario's own n.
fn map_grid(sc: &Scenario, grids: &[usize]) -> usize {
    if grids.contains(&sc.learner.tiles) {
        sc.learner.tiles
    } else {
        grids[grids.len() / 2]
    }
}

/// Passes the whole experiment will train (for a progress bar).
pub fn planned_passes(cfg: &ThesisConfig) -> anyhow::Result<u64> {
    let mut total = 0u64;
    for path in [&cfg.dual, &cfg.single] {
        let sc = load(path, cfg)?;
        let grids = cfg.grids.clone().unwrap_or_else(|| table_grids(&sc));
        total += 2 * grids.len() as u64 * cfg.passes as u64;
        total += cfg.wholearm_passes.unwrap_or(sc.learner.episodes) as u64;
    }
    let sc = load(&cfg.long_rectangle, cfg)?;
    total += cfg.passes as u64 + cfg.wholearm_passes.unwrap_or(sc.learner.episodes) as u64;
    Ok(total * cfg.seeds)
}

/// Trains every group of one scenario.
fn train_groups(
    sc: &Scenario,
    grids: &[usize],
    cfg: &ThesisConfig,
    on_pass: &(dyn Fn(&wholearm::train::PassReport) + Sync),
) -> anyhow::Result<Vec<Group>> {
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let map_n = map_grid(sc, grids);
    let mut groups = Vec::new();
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        for &n in grids {
            let mut s = thesis_problem(sc.clone());
            s.learner.tiles = n;
            s.learner.case = case;
            s.learner.episodes = cfg.passes as usize;
            let mut opts = TrainOptions::new(1, cfg.threads);
            opts.envs_per_world = cfg.envs_per_world;
            opts.keep_learner = false;
            if case == TrainingCase::Multiple && n == map_n {
                opts.rotations = ROTATIONS[1..].to_vec();
            }
            let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
            groups.push(Group {
                config: Config::Thesis,
                case,
                n,
                tilings: 1,
                runs,
            });
        }
    }
    groups.push(train_wholearm(sc, cfg, on_pass)?);
    Ok(groups)
}

/// The scenario's own `train` defaults over every seed, with the rotated tests.
fn train_wholearm(
    sc: &Scenario,
    cfg: &ThesisConfig,
    on_pass: &(dyn Fn(&wholearm::train::PassReport) + Sync),
) -> anyhow::Result<Group> {
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let mut s = sc.clone();
    if let Some(p) = cfg.wholearm_passes {
        s.learner.episodes = p;
    }
    let mut opts = TrainOptions::new((s.learner.episodes / 10).max(1), cfg.threads);
    opts.envs_per_world = cfg.envs_per_world;
    opts.keep_learner = false;
    opts.rotations = ROTATIONS[1..].to_vec();
    let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
    Ok(Group {
        config: Config::Wholearm,
        case: s.learner.case,
        n: s.learner.tiles,
        tilings: s.learner.tilings,
        runs,
    })
}

/// Runs the whole experiment and writes its files; returns the report's path.
pub fn run_thesis(
    cfg: &ThesisConfig,
    on_pass: &(dyn Fn(&wholearm::train::PassReport) + Sync),
) -> anyhow::Result<PathBuf> {
    anyhow::ensure!(
        cfg.seeds >= 2,
        "--seeds: at least 2 (confidence intervals need two)"
    );
    anyhow::ensure!(cfg.passes >= 1, "--passes: at least 1");
    let wall = Instant::now();
    std::fs::create_dir_all(&cfg.out).with_context(|| format!("creating {}", cfg.out.display()))?;
    let mut report = String::new();
    let mut claims = Vec::new();
    writeln!(report, "Reproduce with `{}`.\n", cfg.command())?;
    writeln!(report, "# wholearm: the thesis's simulation experiments\n")?;
    writeln!(
        report,
        "Two learner configurations side by side, each over seeds 0–{} ({} seeds):\n\n\
         * **thesis** — the thesis's algorithm (Figure 2-4): one tiling of n divisions per \
         state dimension for every n of Table 4.1, accumulating traces, γ = 0.99, λ = 0.9, \
         ε = 1/t, Dabney–Barto step size, time-outs as −100 failure states, no prior; the \
         single (region centre) and multiple (six starts) training cases; the greedy \
         policy evaluated over the test points after each of 1..{} passes;\n\
         * **wholearm** — `wholearm train`'s defaults for the scenario (see its `learner` \
         section: region case, offset tilings, base-action prior, time-outs trained as \
         time limits), evaluated after every tenth of its passes.\n\n\
         Every figure is a mean with its 95 % Student-t confidence interval over the seeds \
         (± values, bands in the plots). Comparisons are paired by seed: two-sided exact \
         sign tests. Returns score a time-out as −100 whatever the training semantics. \
         All numbers below come from the CSV files beside this report.\n",
        cfg.seeds - 1,
        cfg.seeds,
        cfg.passes
    )?;
    let mut rotated = String::from(
        "scenario,policy,rotation,seeds,success_mean,success_ci95,success_min,success_max,return_mean,return_ci95\n",
    );
    for (label, path) in [("dual", &cfg.dual), ("single", &cfg.single)] {
        let sc = load(path, cfg)?;
        let grids = cfg.grids.clone().unwrap_or_else(|| table_grids(&sc));
        anyhow::ensure!(!grids.is_empty(), "--grids: at least one grid");
        let groups = train_groups(&sc, &grids, cfg, on_pass)?;
        scenario_section(&sc, label, &grids, &groups, cfg, &mut report, &mut claims)?;
        rotated_rows(&sc, &groups, cfg, &mut rotated)?;
    }
    // The long rectangle: rotated test only (thesis multiple case at its n, and defaults).
    let sc = load(&cfg.long_rectangle, cfg)?;
    let n = sc.learner.tiles;
    let mut s = thesis_problem(sc.clone());
    s.learner.tiles = n;
    s.learner.case = TrainingCase::Multiple;
    s.learner.episodes = cfg.passes as usize;
    let mut opts = TrainOptions::new(0, cfg.threads);
    opts.envs_per_world = cfg.envs_per_world;
    opts.keep_learner = false;
    opts.rotations = ROTATIONS[1..].to_vec();
    let seeds: Vec<u64> = (0..cfg.seeds).collect();
    let runs = train_seeds(&s, &seeds, &opts, on_pass)?;
    let groups = vec![
        Group {
            config: Config::Thesis,
            case: TrainingCase::Multiple,
            n,
            tilings: 1,
            runs,
        },
        train_wholearm(&sc, cfg, on_pass)?,
    ];
    rotated_rows(&sc, &groups, cfg, &mut rotated)?;
    write_atomic(&cfg.out.join("rotations.csv"), rotated.as_bytes())?;
    rotation_section(&rotated, &mut report, &mut claims)?;
    rbf_section(cfg, &mut report, &mut claims)?;
    writeln!(
        report,
        "\n## Claims\n\n| thesis claim | the thesis reported | measured here | verdict |\n|---|---|---|---|"
    )?;
    for c in &claims {
        writeln!(report, "{c}")?;
    }
    writeln!(
        report,
        "\nWall time of this run: {:.0} s on {} thread(s).",
        wall.elapsed().as_secs_f64(),
        wholearm::engine::resolve_threads(cfg.threads)
    )?;
    let path = cfg.out.join("REPORT.md");
    write_atomic(&path, report.as_bytes())?;
    Ok(path)
}

fn pm(e: &Estimate, scale: f64, digits: usize) -> String {
    format!("{:.digits$} ± {:.digits$}", scale * e.mean, scale * e.ci95)
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "reproduced"
    } else {
        "not reproduced"
    }
}

#[allow(clippy::too_many_lines)]
fn scenario_section(
    sc: &Scenario,
    label: &str,
    grids: &[usize],
    groups: &[Group],
    cfg: &ThesisConfig,
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    let out = &cfg.out;
    let (base_recs, base) = evaluate_base(sc, sc.test_region.rotation, cfg.threads)?;
    let kind = if label == "dual" {
        "dual-arm"
    } else {
        "single-arm"
    };
    writeln!(report, "## {} ({kind})\n", sc.name)?;
    writeln!(
        report,
        "Base policy: success {:.0} % (failures: time-out {}, arms touch {}, too far {}), mean return {:.2}.\n",
        100.0 * base.success_rate,
        base.failures.timeout,
        base.failures.arms_touch,
        base.failures.too_far,
        base.mean_return
    )?;
    // Every run's every evaluated pass.
    let mut runs_csv = String::from(
        "config,case,n,tilings,seed,pass,success,mean_return,timeout,arms_touch,too_far,train_secs\n",
    );
    for g in groups {
        for r in &g.runs {
            for p in &r.passes {
                if let Some(s) = &p.greedy {
                    writeln!(
                        runs_csv,
                        "{},{},{},{},{},{},{},{},{},{},{},{}",
                        g.config.name(),
                        g.case.name(),
                        g.n,
                        g.tilings,
                        r.seed,
                        p.pass,
                        s.success_rate,
                        s.mean_return,
                        s.failures.timeout,
                        s.failures.arms_touch,
                        s.failures.too_far,
                        p.train_secs
                    )?;
                }
            }
        }
    }
    write_atomic(&out.join(format!("{label}_runs.csv")), runs_csv.as_bytes())?;
    // Aggregated learning curves (Figs 4-5 .. 4-8).
    let mut learn = String::from(
        "config,case,n,tilings,pass,seeds,success_mean,success_ci95,return_mean,return_ci95,train_secs_mean,train_secs_ci95,base_success,base_return\n",
    );
    for g in groups {
        for (pass, s, e, t) in g.curve() {
            let (s, e, t) = (Estimate::of(&s), Estimate::of(&e), Estimate::of(&t));
            writeln!(
                learn,
                "{},{},{},{},{pass},{},{},{},{},{},{},{},{},{}",
                g.config.name(),
                g.case.name(),
                g.n,
                g.tilings,
                s.n,
                s.mean,
                s.ci95,
                e.mean,
                e.ci95,
                t.mean,
                t.ci95,
                base.success_rate,
                base.mean_return
            )?;
        }
    }
    write_atomic(&out.join(format!("{label}_learning.csv")), learn.as_bytes())?;
    learning_figures(sc, label, groups, &base, cfg)?;
    // Final table.
    let mut fin = String::from(
        "config,case,n,tilings,passes,seeds,success_mean,success_ci95,success_min,success_max,return_mean,return_ci95,return_min,seeds_above_base_success,seeds_above_base_return,sign_p_success,sign_p_return,timeout_mean,arms_touch_mean,too_far_mean,base_success,base_return\n",
    );
    writeln!(
        report,
        "### Greedy policies after the last pass\n\n| configuration | case | n | passes | success % | min–max % | return | seeds above base (success / return) | sign test p (success) | failures per 100: time-out / arms / far |\n|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for g in groups {
        let (s, e) = (g.final_success(), g.final_return());
        let (se, ee) = (Estimate::of(&s), Estimate::of(&e));
        let bs = vec![base.success_rate; s.len()];
        let br = vec![base.mean_return; e.len()];
        let (ts, tr) = (SignTest::of(&s, &bs), SignTest::of(&e, &br));
        let mode = |f: &dyn Fn(&Summary) -> u32| {
            g.runs.iter().map(|r| f(&r.summary) as f64).sum::<f64>() / g.runs.len().max(1) as f64
        };
        let (mt, ma, mf) = (
            mode(&|s| s.failures.timeout),
            mode(&|s| s.failures.arms_touch),
            mode(&|s| s.failures.too_far),
        );
        let points = (sc.test_region.grid * sc.test_region.grid) as f64;
        let passes = g.runs.first().map_or(0, |r| r.passes.len());
        writeln!(
            fin,
            "{},{},{},{},{passes},{},{},{},{},{},{},{},{},{},{},{},{},{mt},{ma},{mf},{},{}",
            g.config.name(),
            g.case.name(),
            g.n,
            g.tilings,
            se.n,
            se.mean,
            se.ci95,
            se.min,
            se.max,
            ee.mean,
            ee.ci95,
            ee.min,
            ts.wins,
            tr.wins,
            ts.p_value,
            tr.p_value,
            base.success_rate,
            base.mean_return
        )?;
        writeln!(
            report,
            "| {} | {} | {}{} | {passes} | {} | {:.0}–{:.0} | {} | {} / {} of {} | {:.3} | {:.0} / {:.0} / {:.0} |",
            g.config.name(),
            g.case.name(),
            g.n,
            if g.tilings > 1 { format!(" × {} tilings", g.tilings) } else { String::new() },
            pm(&se, 100.0, 1),
            100.0 * se.min,
            100.0 * se.max,
            pm(&ee, 1.0, 2),
            ts.wins,
            tr.wins,
            s.len(),
            ts.p_value,
            100.0 * mt / points,
            100.0 * ma / points,
            100.0 * mf / points
        )?;
    }
    write_atomic(&out.join(format!("{label}_final.csv")), fin.as_bytes())?;
    writeln!(report)?;
    // Claims on this scenario.
    let thesis: Vec<&Group> = groups
        .iter()
        .filter(|g| g.config == Config::Thesis)
        .collect();
    let beats: Vec<(String, bool, bool)> = thesis
        .iter()
        .map(|g| {
            let (s, e) = (g.final_success(), g.final_return());
            let ts = SignTest::of(&s, &vec![base.success_rate; s.len()]);
            let tr = SignTest::of(&e, &vec![base.mean_return; e.len()]);
            (
                format!("{} n={}", g.case.name(), g.n),
                ts.wins > ts.losses && ts.p_value < 0.05,
                tr.wins > tr.losses && tr.p_value < 0.05,
            )
        })
        .collect();
    let both = beats.iter().filter(|b| b.1 && b.2).count();
    let ret_only = beats.iter().filter(|b| !b.1 && b.2).count();
    let thesis_reported = if label == "dual" {
        "base far below the learned policies (Fig 4-2a); n = 2 never better than base, n > 2 better (Fig 4-6)"
    } else {
        "learned policies above base; multiple best (Fig 4-2b); noisy, some (case, n) below base in success but all above in return (Figs 4-7, 4-8)"
    };
    claims.push(format!(
        "| {}: learned policies beat the base policy (success and return) | {thesis_reported} | thesis configuration after {} passes: {both} of {} (case, n) significantly above base on both (sign test p < 0.05, {} seeds), {ret_only} on return only | {} |",
        sc.name,
        cfg.passes,
        beats.len(),
        cfg.seeds,
        if 2 * both >= beats.len() { "reproduced" } else if both + ret_only > 0 { "partly" } else { "not reproduced" }
    ));
    // Failure modes: the thesis's dual-arm base failed only by links touching, its
    // learned policies only by time-outs; single-arm failures were time-outs and
    // pushing the object out of reach.
    let modes = |g: &Group| {
        let k = g.runs.len().max(1) as f64;
        let f = |m: &dyn Fn(&Summary) -> u32| {
            g.runs.iter().map(|r| m(&r.summary) as f64).sum::<f64>() / k
        };
        (
            f(&|s| s.failures.timeout),
            f(&|s| s.failures.arms_touch),
            f(&|s| s.failures.too_far),
        )
    };
    let learned: Vec<String> = thesis
        .iter()
        .map(|g| {
            let (t, a, f) = modes(g);
            format!("{} n={}: {t:.0}/{a:.0}/{f:.0}", g.case.name(), g.n)
        })
        .collect();
    let (lt, la, lf) = thesis.iter().fold((0.0, 0.0, 0.0), |acc, g| {
        let (t, a, f) = modes(g);
        (acc.0 + t, acc.1 + a, acc.2 + f)
    });
    let (reported, ok) = if label == "dual" {
        (
            "base fails only by links touching; learned policies only by time-outs; never too far (§4.1.3)",
            base.failures.timeout == 0 && base.failures.too_far == 0 && lt > la && lf == 0.0,
        )
    } else {
        (
            "time-outs and object too far; base mostly too far (§4.1.3)",
            base.failures.too_far > 0 && lf > 0.0,
        )
    };
    claims.push(format!(
        "| {}: failure modes | {reported} | base time-out/arms/too-far {}/{}/{}; thesis configuration, mean per seed: {} | {} |",
        sc.name,
        base.failures.timeout,
        base.failures.arms_touch,
        base.failures.too_far,
        learned.join("; "),
        verdict(ok)
    ));
    if label == "dual" {
        let above = |g: &Group| Estimate::of(&g.final_success()).mean > base.success_rate;
        let two: Vec<&&Group> = thesis.iter().filter(|g| g.n == 2).collect();
        let more: Vec<&&Group> = thesis.iter().filter(|g| g.n > 2).collect();
        let txt: Vec<String> = thesis
            .iter()
            .map(|g| {
                format!(
                    "{} n={} {:.0} %",
                    g.case.name(),
                    g.n,
                    100.0 * Estimate::of(&g.final_success()).mean
                )
            })
            .collect();
        claims.push(format!(
            "| {}: n = 2 never beats the base policy, n > 2 does | Fig 4-6 | mean success after {} passes (base {:.0} %): {} | {} |",
            sc.name,
            cfg.passes,
            100.0 * base.success_rate,
            txt.join("; "),
            verdict(!two.is_empty() && two.iter().all(|g| !above(g)) && more.iter().all(|g| above(g)))
        ));
    }
    if let Some(w) = groups.iter().find(|g| g.config == Config::Wholearm) {
        let s = Estimate::of(&w.final_success());
        let above = w
            .final_success()
            .iter()
            .filter(|&&x| x > base.success_rate)
            .count();
        let above_r = w
            .final_return()
            .iter()
            .filter(|&&x| x > base.mean_return)
            .count();
        claims.push(format!(
            "| {}: (wholearm) the default learner beats the base policy on every seed | — | success {} % (min {:.0} %) against base {:.0} %; above base on {above} / {} seeds in success, {above_r} / {} in return | {} |",
            sc.name,
            pm(&s, 100.0, 1),
            100.0 * s.min,
            100.0 * base.success_rate,
            w.runs.len(),
            w.runs.len(),
            if above == w.runs.len() && above_r == w.runs.len() { "holds" } else { "does not hold" }
        ));
    }
    // Multiple against single, paired by (n, seed).
    let (mut ms, mut ss) = (Vec::new(), Vec::new());
    let mut per_n = Vec::new();
    for &n in grids {
        let pick = |case| thesis.iter().find(|g| g.case == case && g.n == n);
        if let (Some(m), Some(s)) = (pick(TrainingCase::Multiple), pick(TrainingCase::Single)) {
            let (a, b) = (m.final_success(), s.final_success());
            let t = SignTest::of(&a, &b);
            per_n.push(format!(
                "n={n}: {:.0} vs {:.0} %, {}–{} (p {:.3})",
                100.0 * Estimate::of(&a).mean,
                100.0 * Estimate::of(&b).mean,
                t.wins,
                t.losses,
                t.p_value
            ));
            ms.extend(a);
            ss.extend(b);
        }
    }
    let pooled = SignTest::of(&ms, &ss);
    claims.push(format!(
        "| {}: multiple training beats single training | {} | success, multiple vs single, paired by seed: {}; pooled over every (n, seed) {}–{} (ties {}), sign test p = {:.3} | {} |",
        sc.name,
        if label == "dual" { "both learned policies far above base; no clear order (Fig 4-2a)" } else { "multiple best in success and return (Fig 4-2b)" },
        per_n.join("; "),
        pooled.wins,
        pooled.losses,
        pooled.ties,
        pooled.p_value,
        verdict(pooled.wins > pooled.losses && pooled.p_value < 0.05)
    ));
    // Most learning in the first pass: share of the final gain over base reached after
    // pass 1, per seed, for every thesis (case, n) whose final gain is positive.
    let mut shares = Vec::new();
    for g in &thesis {
        for r in &g.runs {
            let first = r.passes.first().and_then(|p| p.greedy.as_ref());
            let last = r.passes.last().and_then(|p| p.greedy.as_ref());
            if let (Some(f), Some(l)) = (first, last) {
                let gain = l.mean_return - base.mean_return;
                if gain > 1e-9 {
                    shares.push(((f.mean_return - base.mean_return) / gain).clamp(-1.0, 1.0));
                }
            }
        }
    }
    let sh = Estimate::of(&shares);
    claims.push(format!(
        "| {}: most learning happens in the first episode | curves peak or converge after one episode (§4.1.5) | share of the final gain in mean return over base reached after pass 1 (clamped to [−1, 1]), over the {} (case, n, seed) runs of the thesis configuration that end above base: {} | {} |",
        sc.name,
        sh.n,
        if sh.n > 0 { pm(&sh, 1.0, 2) } else { "none".into() },
        verdict(sh.n > 0 && sh.mean - sh.ci95 > 0.5)
    ));
    grasp_section(sc, label, grids, groups, &base_recs, cfg, report, claims)?;
    // Learning time (Fig 4-5): per (case, n), cumulative seconds after the last pass.
    let time_at = |case, n| {
        thesis.iter().find(|g| g.case == case && g.n == n).map(|g| {
            Estimate::of(
                &g.runs
                    .iter()
                    .filter_map(|r| r.passes.last().map(|p| p.train_secs))
                    .collect::<Vec<_>>(),
            )
        })
    };
    let (lo, hi) = (grids[0], grids[grids.len() - 1]);
    if let (Some(sl), Some(ml), Some(mh)) = (
        time_at(TrainingCase::Single, lo),
        time_at(TrainingCase::Multiple, lo),
        time_at(TrainingCase::Multiple, hi),
    ) {
        claims.push(format!(
            "| {}: learning time grows with the training starts, the passes and n | multiple > single; more episodes and more tiles take longer (Fig 4-5) | after {} passes, training time per run (a batch's ÷ its seeds): single n={lo} {:.3} s, multiple n={lo} {:.3} s, multiple n={hi} {:.3} s | {} |",
            sc.name,
            cfg.passes,
            sl.mean,
            ml.mean,
            mh.mean,
            verdict(ml.mean > sl.mean && mh.mean >= ml.mean)
        ));
    }
    writeln!(
        report,
        "Figures: `{label}_success_single.svg`, `{label}_success_multiple.svg`, `{label}_return_single.svg`, `{label}_return_multiple.svg` (Figs 4-6…4-8), `{label}_time.svg` (Fig 4-5), `{label}_outcomes.svg` (Fig 4-2), `{label}_terminal.svg` (Figs 4-3/4-4). Data: `{label}_runs.csv` (every run after every evaluated pass), `{label}_learning.csv`, `{label}_final.csv`, `{label}_maps.csv`.\n"
    )?;
    Ok(())
}

/// Figs 4-5 … 4-8: success, return and time against passes, one line per n, bands.
fn learning_figures(
    sc: &Scenario,
    label: &str,
    groups: &[Group],
    base: &Summary,
    cfg: &ThesisConfig,
) -> anyhow::Result<()> {
    let out = &cfg.out;
    let band = |g: &Group, f: usize, scale: f64| -> Series {
        let c = g.curve();
        Series {
            name: format!("{} (±95% CI, {} seeds)", g.label(), g.runs.len()),
            points: c
                .iter()
                .map(|(p, s, e, t)| {
                    let v = [s, e, t][f];
                    (*p as f64, scale * Estimate::of(v).mean)
                })
                .collect(),
            spread: Some(
                c.iter()
                    .map(|(_, s, e, t)| scale * Estimate::of([s, e, t][f]).ci95)
                    .collect(),
            ),
        }
    };
    let passes = cfg.passes as f64;
    let flat = |v: f64| Series {
        name: "base policy".into(),
        points: vec![(1.0, v), (passes.max(2.0), v)],
        spread: None,
    };
    let thesis = |case| {
        groups
            .iter()
            .filter(move |g| g.config == Config::Thesis && g.case == case)
    };
    let opts = ChartOpts {
        bands: true,
        ..ChartOpts::default()
    };
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        let mut s: Vec<Series> = thesis(case).map(|g| band(g, 0, 100.0)).collect();
        s.push(flat(100.0 * base.success_rate));
        line_chart_with(
            &out.join(format!("{label}_success_{}.svg", case.name())),
            &format!(
                "{}: greedy success, {} training case (thesis configuration)",
                sc.name,
                case.name()
            ),
            "passes over the training starts (episode count)",
            "success over the test points (%)",
            &s,
            &ChartOpts {
                y_range: Some((0.0, 100.0)),
                ..opts.clone()
            },
        )?;
        let mut r: Vec<Series> = thesis(case).map(|g| band(g, 1, 1.0)).collect();
        r.push(flat(base.mean_return));
        line_chart_with(
            &out.join(format!("{label}_return_{}.svg", case.name())),
            &format!(
                "{}: greedy mean discounted return, {} training case",
                sc.name,
                case.name()
            ),
            "passes over the training starts (episode count)",
            "mean discounted return",
            &r,
            &opts,
        )?;
    }
    let t: Vec<Series> = groups
        .iter()
        .filter(|g| g.config == Config::Thesis)
        .map(|g| band(g, 2, 1.0))
        .collect();
    line_chart_with(
        &out.join(format!("{label}_time.svg")),
        &format!(
            "{}: learning time per run (a batch's training time ÷ its seeds, thesis configuration)",
            sc.name
        ),
        "passes over the training starts (episode count)",
        "cumulative training seconds (log scale)",
        &t,
        &ChartOpts {
            log_y: true,
            ..opts.clone()
        },
    )?;
    if let Some(w) = groups.iter().find(|g| g.config == Config::Wholearm) {
        let mut s = vec![band(w, 0, 100.0)];
        let last = w.runs.first().map_or(1, |r| r.passes.len()) as f64;
        s.push(Series {
            name: "base policy".into(),
            points: vec![
                (1.0, 100.0 * base.success_rate),
                (last.max(2.0), 100.0 * base.success_rate),
            ],
            spread: None,
        });
        line_chart_with(
            &out.join(format!("{label}_success_wholearm.svg")),
            &format!("{}: greedy success, wholearm defaults", sc.name),
            "passes",
            "success over the test points (%)",
            &s,
            &ChartOpts {
                y_range: Some((0.0, 100.0)),
                ..opts
            },
        )?;
    }
    Ok(())
}

fn mark(o: Outcome) -> Mark {
    match o {
        Outcome::Goal => Mark::Goal,
        Outcome::Timeout => Mark::Timeout,
        Outcome::ArmsTouch => Mark::ArmsTouch,
        Outcome::TooFar => Mark::TooFar,
        Outcome::NonFinite => Mark::Other,
    }
}

/// The robot at its zero pose and the test region, for the terminal-pose figures.
fn scene(sc: &Scenario) -> Scene {
    let r = &sc.robot;
    // At all joints zero an arm points straight out sideways from its shoulder.
    let arm = |sign: f64| {
        let y = r.shoulder[1] as f64;
        let mut x = sign * r.shoulder[0] as f64;
        r.links
            .iter()
            .map(|l| {
                let a = x;
                x += sign * l.length as f64;
                ((a, y), (x, y), l.radius as f64)
            })
            .collect()
    };
    Scene {
        torso_center: (r.torso_center[0] as f64, r.torso_center[1] as f64),
        torso_half_extents: (
            r.torso_half_extents[0] as f64,
            r.torso_half_extents[1] as f64,
        ),
        arms: vec![arm(1.0), arm(-1.0)],
        region_center: (
            sc.test_region.center[0] as f64,
            sc.test_region.center[1] as f64,
        ),
        region_size: sc.test_region.size as f64,
    }
}

/// Where one policy's successful grasps end (a row of the report's table).
struct GraspRow {
    name: String,
    grasps: usize,
    /// Share with the torso in the closing contact set.
    torso: f64,
    /// Mean displacement of the object, m.
    moved: f64,
    /// Share ending nearer the torso (smaller y) than they started.
    closer: f64,
    /// Mean final y, m.
    final_y: f64,
    /// Share ending outside the test region.
    outside: f64,
    /// The most frequent closing contact sets with their shares.
    sets: String,
}

/// Figs 4-2 … 4-4 and the torso-contact claim.
#[allow(clippy::too_many_arguments)]
fn grasp_section(
    sc: &Scenario,
    label: &str,
    grids: &[usize],
    groups: &[Group],
    base: &[EpisodeRecord],
    cfg: &ThesisConfig,
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    let out = &cfg.out;
    let n0 = map_grid(sc, grids);
    let thesis = |case| {
        groups
            .iter()
            .find(|g| g.config == Config::Thesis && g.case == case && g.n == n0)
    };
    // Per test point: the outcome of seed 0's policy, and the share of seeds succeeding.
    let mut maps = String::from(
        "policy,point,start_x,start_y,outcome_seed0,final_x_seed0,final_y_seed0,touchers_seed0,success_share\n",
    );
    let mut panels = Vec::new();
    let mut terminal = Vec::new();
    let mut torso_rows = Vec::new();
    let mut add =
        |name: &str, runs: Vec<&[EpisodeRecord]>, starts: Vec<[f32; 3]>| -> anyhow::Result<()> {
            let Some(first) = runs.first() else {
                return Ok(());
            };
            for (i, r) in first.iter().enumerate() {
                let share = runs
                    .iter()
                    .filter(|recs| recs.get(i).is_some_and(|x| x.outcome == Outcome::Goal))
                    .count() as f64
                    / runs.len() as f64;
                writeln!(
                    maps,
                    "{name},{i},{},{},{},{},{},{},{share}",
                    r.start[0],
                    r.start[1],
                    r.outcome.as_str(),
                    r.final_pose[0],
                    r.final_pose[1],
                    wholearm::eval::touchers_name(r.touchers)
                )?;
            }
            panels.push(OutcomePanel {
                title: format!(
                    "{name} ({} %)",
                    first.iter().filter(|r| r.outcome == Outcome::Goal).count() * 100
                        / first.len().max(1)
                ),
                points: first
                    .iter()
                    .map(|r| ((r.start[0] as f64, r.start[1] as f64), mark(r.outcome)))
                    .collect(),
                training_starts: starts.iter().map(|s| (s[0] as f64, s[1] as f64)).collect(),
            });
            terminal.push(Series {
                name: format!("{name}: object at the end of successful grasps"),
                points: first
                    .iter()
                    .filter(|r| r.outcome == Outcome::Goal)
                    .map(|r| (r.final_pose[0] as f64, r.final_pose[1] as f64))
                    .collect(),
                spread: None,
            });
            // Over every seed: successful grasps with the torso in the closing contact set,
            // displacement and where they end.
            let goals: Vec<&EpisodeRecord> = runs
                .iter()
                .flat_map(|recs| recs.iter())
                .filter(|r| r.outcome == Outcome::Goal)
                .collect();
            if !goals.is_empty() {
                let k = goals.len() as f64;
                let torso = goals.iter().filter(|r| r.touchers & TORSO_BIT != 0).count() as f64 / k;
                let moved = goals
                    .iter()
                    .map(|r| {
                        ((r.final_pose[0] - r.start[0]).hypot(r.final_pose[1] - r.start[1])) as f64
                    })
                    .sum::<f64>()
                    / k;
                let closer = goals
                    .iter()
                    .filter(|r| r.final_pose[1] < r.start[1])
                    .count() as f64
                    / k;
                let final_y = goals.iter().map(|r| r.final_pose[1] as f64).sum::<f64>() / k;
                let half = 0.5 * sc.test_region.size;
                let outside = goals
                    .iter()
                    .filter(|r| {
                        (r.final_pose[0] - sc.test_region.center[0]).abs() > half
                            || (r.final_pose[1] - sc.test_region.center[1]).abs() > half
                    })
                    .count() as f64
                    / k;
                // The most frequent closing contact sets.
                let mut sets: Vec<(u16, usize)> = Vec::new();
                for r in &goals {
                    match sets.iter_mut().find(|s| s.0 == r.touchers) {
                        Some(s) => s.1 += 1,
                        None => sets.push((r.touchers, 1)),
                    }
                }
                sets.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
                let sets = sets
                    .iter()
                    .take(3)
                    .map(|(m, c)| {
                        format!(
                            "{} {:.0} %",
                            wholearm::eval::touchers_name(*m),
                            100.0 * *c as f64 / k
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(", ");
                torso_rows.push(GraspRow {
                    name: name.to_string(),
                    grasps: goals.len(),
                    torso,
                    moved,
                    closer,
                    final_y,
                    outside,
                    sets,
                });
            }
            Ok(())
        };
    add("base", vec![base], Vec::new())?;
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        if let Some(g) = thesis(case) {
            let runs: Vec<&[EpisodeRecord]> = g.runs.iter().map(|r| r.records.as_slice()).collect();
            add(
                &format!("thesis {} n={n0}", case.name()),
                runs,
                case_starts(sc, case),
            )?;
        }
    }
    if let Some(w) = groups.iter().find(|g| g.config == Config::Wholearm) {
        let runs: Vec<&[EpisodeRecord]> = w.runs.iter().map(|r| r.records.as_slice()).collect();
        add("wholearm defaults", runs, Vec::new())?;
    }
    write_atomic(&out.join(format!("{label}_maps.csv")), maps.as_bytes())?;
    outcome_panels(
        &out.join(format!("{label}_outcomes.svg")),
        &format!(
            "{}: outcome from each test point (seed 0; stars: training starts)",
            sc.name
        ),
        &panels,
    )?;
    terminal_poses(
        &out.join(format!("{label}_terminal.svg")),
        &format!(
            "{}: object at the end of successful grasps (seed 0), robot at its zero pose",
            sc.name
        ),
        &scene(sc),
        &terminal,
    )?;
    writeln!(
        report,
        "### Where grasps end\n\nOver every seed's successful grasps (thesis configuration at n = {n0}; the torso's front face is y = 0; contact owners: `torso`, `r0`…`r2` right upper arm to wrist, `l0`…`l2` left):\n\n| policy | grasps | torso in the closing contacts | most frequent closing contact sets | mean displacement (m) | end nearer the torso than the start | mean final y (m) | end outside the test region |\n|---|---|---|---|---|---|---|---|"
    )?;
    for g in &torso_rows {
        writeln!(
            report,
            "| {} | {} | {:.0} % | {} | {:.3} | {:.0} % | {:.3} | {:.0} % |",
            g.name,
            g.grasps,
            100.0 * g.torso,
            g.sets,
            g.moved,
            100.0 * g.closer,
            g.final_y,
            100.0 * g.outside
        )?;
    }
    writeln!(report)?;
    if let Some(g) = torso_rows
        .iter()
        .find(|r| r.name.starts_with("thesis multiple"))
    {
        claims.push(format!(
            "| {}: the robot pushes the object into its torso to use it as a contact | successful grasps end close together, the object moved to the torso (Figs 4-3, 4-4){} | thesis multiple case, n = {n0}, all seeds: torso in the closing contact set of {:.0} % of successful grasps (most frequent sets: {}); mean displacement {:.3} m; {:.0} % end nearer the torso; {:.0} % end outside the test region | {} |",
            sc.name,
            if label == "single" { "; single-arm grasps mostly end outside the test region" } else { "" },
            100.0 * g.torso,
            g.sets,
            g.moved,
            100.0 * g.closer,
            100.0 * g.outside,
            verdict(g.torso > 0.5 && g.closer > 0.5)
        ));
    }
    Ok(())
}

/// Rows of `rotations.csv` for one scenario: base and both configurations' policies
/// (thesis multiple case at the map grid; wholearm defaults) at every rotation.
fn rotated_rows(
    sc: &Scenario,
    groups: &[Group],
    cfg: &ThesisConfig,
    csv: &mut String,
) -> anyhow::Result<()> {
    for &rot in &ROTATIONS {
        let (_, b) = evaluate_base(sc, rot, cfg.threads)?;
        writeln!(
            csv,
            "{},base,{rot},1,{},0,{},{},{},0",
            sc.name, b.success_rate, b.success_rate, b.success_rate, b.mean_return
        )?;
    }
    for g in groups
        .iter()
        .filter(|g| g.runs.iter().all(|r| !r.rotated.is_empty()))
    {
        for (k, &rot) in ROTATIONS.iter().enumerate() {
            let pick = |r: &TrainRun| -> Summary {
                if k == 0 {
                    r.summary.clone()
                } else {
                    r.rotated[k - 1].1.clone()
                }
            };
            let s: Vec<f64> = g.runs.iter().map(|r| pick(r).success_rate).collect();
            let e: Vec<f64> = g.runs.iter().map(|r| pick(r).mean_return).collect();
            let (s, e) = (Estimate::of(&s), Estimate::of(&e));
            writeln!(
                csv,
                "{},{},{rot},{},{},{},{},{},{},{}",
                sc.name,
                g.label(),
                s.n,
                s.mean,
                s.ci95,
                s.min,
                s.max,
                e.mean,
                e.ci95
            )?;
        }
    }
    Ok(())
}

/// The rotated-test table, from `rotations.csv`'s rows.
fn rotation_section(
    csv: &str,
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    writeln!(
        report,
        "## Rotated objects (Tables 4.2/4.3 test π/4 and π/2)\n\nPolicies trained at rotation 0, evaluated with the object turned by θ at every test point; success %, mean ± 95 % CI over seeds (`rotations.csv`).\n\n| scenario | policy | θ = 0 | θ = π/4 | θ = π/2 |\n|---|---|---|---|---|"
    )?;
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for r in &rows {
        if !keys.contains(&(r[0], r[1])) {
            keys.push((r[0], r[1]));
        }
    }
    let mut drops = Vec::new();
    for (scn, pol) in keys {
        let cells: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r[0] == scn && r[1] == pol)
            .map(|r| {
                (
                    r[4].parse().unwrap_or(f64::NAN),
                    r[5].parse().unwrap_or(f64::NAN),
                )
            })
            .collect();
        let txt: Vec<String> = cells
            .iter()
            .map(|(m, c)| {
                if *c > 0.0 {
                    format!("{:.0} ± {:.0}", 100.0 * m, 100.0 * c)
                } else {
                    format!("{:.0}", 100.0 * m)
                }
            })
            .collect();
        writeln!(report, "| {scn} | {pol} | {} |", txt.join(" | "))?;
        if pol.starts_with("wholearm") && cells.len() == 3 {
            drops.push(format!(
                "{scn}: {:.0} → {:.0} / {:.0} %",
                100.0 * cells[0].0,
                100.0 * cells[1].0,
                100.0 * cells[2].0
            ));
        }
    }
    writeln!(report)?;
    claims.push(format!(
        "| Rotation is the main cause of failures (on the PR2) | most real-robot failures came from rotated objects (Tables 4.2/4.3) | wholearm defaults trained at θ = 0, success at θ = 0 → π/4 / π/2: {} | measured (no simulator figure in the thesis) |",
        drops.join("; ")
    ));
    Ok(())
}

/// Fig 4-1: RBF against tile coding, single-arm, seconds per SARSA episode.
fn rbf_section(
    cfg: &ThesisConfig,
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    let sc = thesis_problem(load(&cfg.single, cfg)?);
    let grids = cfg.grids.clone().unwrap_or_else(|| table_grids(&sc));
    let mut csv = String::from(
        "n,tile_seconds_per_episode,rbf_seconds_per_episode,tile_learner_seconds_per_episode,rbf_learner_seconds_per_episode,learner_ratio\n",
    );
    let (mut ts, mut rs, mut tl, mut rl) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &n in &grids {
        let (t, tlv) = episode_time(&sc, FeatureKind::Tiles, n, 5)?;
        let (r, rlv) = episode_time(&sc, FeatureKind::Rbf, n, 1)?;
        writeln!(csv, "{n},{t},{r},{tlv},{rlv},{}", rlv / tlv.max(1e-12))?;
        ts.push((n as f64, t));
        rs.push((n as f64, r));
        tl.push((n as f64, tlv));
        rl.push((n as f64, rlv));
    }
    write_atomic(&cfg.out.join("fig4-1_rbf_vs_tiles.csv"), csv.as_bytes())?;
    let series = |name: &str, points: &[(f64, f64)]| Series {
        name: name.into(),
        points: points.to_vec(),
        spread: None,
    };
    line_chart_with(
        &cfg.out.join("fig4-1_rbf_vs_tiles.svg"),
        "Time per SARSA episode, single-arm (one run per point)",
        "grid divisions n",
        "seconds per episode (log scale)",
        &[
            series("tile coding, whole episode", &ts),
            series("RBF, whole episode", &rs),
            series("tile coding, learner only", &tl),
            series("RBF, learner only", &rl),
        ],
        &ChartOpts {
            log_y: true,
            ..ChartOpts::default()
        },
    )?;
    let last = tl.len() - 1;
    let ratio = rl[last].1 / tl[last].1.max(1e-12);
    let first = rl[0].1 / tl[0].1.max(1e-12);
    writeln!(
        report,
        "## RBF against tile coding (Fig 4-1)\n\nSeconds per SARSA episode on the single-arm problem, one timed run per grid (`fig4-1_rbf_vs_tiles.csv`, `fig4-1_rbf_vs_tiles.svg`): learner time (action choice and updates) RBF / tiles = {first:.1}× at n = {} and {ratio:.0}× at n = {}.\n",
        grids[0], grids[last]
    )?;
    claims.push(format!(
        "| Tile coding is far cheaper per episode than RBF, the gap growing with n | RBF time grows steeply with n, tile coding stays nearly flat (Fig 4-1) | learner time per episode, RBF / tile: {first:.1}× at n = {}, {ratio:.0}× at n = {}; whole episodes with physics: {:.1}× → {:.1}× | {} |",
        grids[0],
        grids[last],
        rs[0].1 / ts[0].1,
        rs[last].1 / ts[last].1,
        verdict(ratio > 10.0 && ratio > first)
    ));
    Ok(())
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
