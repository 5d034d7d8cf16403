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

//!
//! The files of the module, in the order of the report: `config` (the settings),
//! `groups` (the runs: the thesis's problem, the grids of Table 4.1), `tables` (per
//! scenario: CSV and the final table), `figures` (the learning curves, Figs 4-5…4-8),
//! `claims` (the claims on each scenario), `grasps` (where grasps end, Figs
//! 4-2…4-4), `rotations` (the rotated test), `profiling` (RBF against tiles, Fig
//! 4-1) and `report` (the opening and closing of `REPORT.md`).

mod claims;
mod config;
mod figures;
mod grasps;
mod groups;
mod profiling;
mod report;
mod rotations;
mod tables;

use std::f32::consts::{FRAC_PI_2, FRAC_PI_4};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use wholearm::eval::write_atomic;

pub use config::{default_out, ThesisConfig};
use groups::{load, table_grids, train_groups, train_long_rectangle, train_wholearm, OnPass};

/// Object rotations of the rotated test, rad (the thesis's Tables 4.2/4.3).
pub const ROTATIONS: [f32; 3] = [0.0, FRAC_PI_4, FRAC_PI_2];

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

/// Runs the whole experiment and writes its files; returns the report's path.
///
/// In order: the report's opening; per reference scenario its groups trained, its
/// section and its rows of the rotated test; the long rectangle's rotated test;
/// `rotations.csv` and its section; RBF against tiles; the claims table.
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
    report::write_intro(cfg, &mut report)?;
    let mut rotated = String::from(rotations::CSV_HEADER);
    let mut parts = report::Parts::default();
    for (label, path) in [("dual", &cfg.dual), ("single", &cfg.single)] {
        reference_scenario(
            label,
            path,
            cfg,
            on_pass,
            &mut report,
            &mut claims,
            &mut rotated,
            &mut parts,
        )?;
    }
    let t = Instant::now();
    let sc = load(&cfg.long_rectangle, cfg)?;
    let groups = train_long_rectangle(&sc, cfg, on_pass)?;
    rotations::rotated_rows(&sc, &groups, cfg, &mut rotated)?;
    write_atomic(&cfg.out.join("rotations.csv"), rotated.as_bytes())?;
    rotations::rotation_section(&rotated, &mut report, &mut claims)?;
    parts.lap("long rectangle: both groups and the rotated test", t);
    let t = Instant::now();
    profiling::rbf_section(cfg, &mut report, &mut claims)?;
    parts.lap("RBF against tiles (Fig 4-1)", t);
    report::write_claims(&claims, &mut report)?;
    report::write_wall_time(wall, cfg, &parts, &mut report)?;
    let path = cfg.out.join("REPORT.md");
    write_atomic(&path, report.as_bytes())?;
    Ok(path)
}

/// One reference scenario (`label` `dual` or `single`): its groups trained, its section
/// of the report and its files, its rows of `rotations.csv`; the time of each part in
/// `parts`.
#[allow(clippy::too_many_arguments)] // the report's parts, each written in turn
fn reference_scenario(
    label: &str,
    path: &std::path::Path,
    cfg: &ThesisConfig,
    on_pass: OnPass<'_>,
    report: &mut String,
    claims: &mut Vec<String>,
    rotated: &mut String,
    parts: &mut report::Parts,
) -> anyhow::Result<()> {
    let sc = load(path, cfg)?;
    let grids = cfg.grids.clone().unwrap_or_else(|| table_grids(&sc));
    anyhow::ensure!(!grids.is_empty(), "--grids: at least one grid");
    let t = Instant::now();
    let mut groups = train_groups(&sc, &grids, cfg, on_pass)?;
    parts.lap(&format!("{label}: thesis-configuration groups"), t);
    let t = Instant::now();
    groups.push(train_wholearm(&sc, cfg, on_pass)?);
    parts.lap(&format!("{label}: wholearm's defaults"), t);
    let t = Instant::now();
    tables::scenario_section(&sc, label, &grids, &groups, cfg, report, claims)?;
    rotations::rotated_rows(&sc, &groups, cfg, rotated)?;
    parts.lap(&format!("{label}: tables, maps and the rotated test"), t);
    Ok(())
}
