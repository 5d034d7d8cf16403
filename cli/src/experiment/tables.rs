//! One reference scenario's section of the report: its heading, the CSV of every run
//! and of the learning curves, and the table of the greedy policies after the last pass;
//! the figures, claims and grasp maps that follow come from the sibling files.

use std::fmt::Write as _;

use crate::stats::{Estimate, SignTest};
use wholearm::eval::{evaluate_base, write_atomic, Summary};
use wholearm::scenario::Scenario;

use super::groups::{Config, Group};
use super::report::pm;
use super::{claims, figures, grasps, ThesisConfig};

/// One reference scenario's trained groups and its base policy: what every step of its
/// section reads.
pub(super) struct Section<'a> {
    /// The scenario, as the experiment loaded it.
    pub(super) sc: &'a Scenario,
    /// `dual` or `single`: the prefix of its files.
    pub(super) label: &'a str,
    /// The thesis configuration's grids.
    pub(super) grids: &'a [usize],
    /// Every group trained on it, the thesis configuration's first.
    pub(super) groups: &'a [Group],
    /// The experiment's settings.
    pub(super) cfg: &'a ThesisConfig,
    /// The base policy over the test points.
    pub(super) base: Summary,
}

impl Section<'_> {
    /// The thesis configuration's groups.
    pub(super) fn thesis(&self) -> Vec<&Group> {
        self.groups
            .iter()
            .filter(|g| g.config == Config::Thesis)
            .collect()
    }

    /// The wholearm configuration's group, if trained.
    pub(super) fn wholearm(&self) -> Option<&Group> {
        self.groups.iter().find(|g| g.config == Config::Wholearm)
    }
}

/// The scenario's section of the report and its files, in order: heading and base
/// policy, `{label}_runs.csv`, `{label}_learning.csv`, the learning figures, the final
/// table (`{label}_final.csv`), the claims, where grasps end, the learning-time claim
/// and the list of the section's files.
pub(super) fn scenario_section(
    sc: &Scenario,
    label: &str,
    grids: &[usize],
    groups: &[Group],
    cfg: &ThesisConfig,
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    let (base_recs, base) = evaluate_base(sc, sc.test_region.rotation, cfg.threads)?;
    let s = Section {
        sc,
        label,
        grids,
        groups,
        cfg,
        base,
    };
    write_heading(&s, report)?;
    write_runs_csv(&s)?;
    write_learning_csv(&s)?;
    figures::learning_figures(&s)?;
    final_table(&s, report)?;
    claims::push_scenario_claims(&s, claims);
    grasps::grasp_section(&s, &base_recs, report, claims)?;
    claims::push_learning_time(&s, claims);
    write_file_list(label, report)
}

/// The section's heading and the base policy's figures.
fn write_heading(s: &Section<'_>, report: &mut String) -> anyhow::Result<()> {
    let (sc, label, base) = (s.sc, s.label, &s.base);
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
    Ok(())
}

/// `{label}_runs.csv`: every run's every evaluated pass.
fn write_runs_csv(s: &Section<'_>) -> anyhow::Result<()> {
    let (label, groups, out) = (s.label, s.groups, &s.cfg.out);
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
    Ok(())
}

/// `{label}_learning.csv`: the learning curves over seeds (Figs 4-5 … 4-8).
fn write_learning_csv(s: &Section<'_>) -> anyhow::Result<()> {
    let (label, groups, out, base) = (s.label, s.groups, &s.cfg.out, &s.base);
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
    Ok(())
}

/// The table of the greedy policies after the last pass, and `{label}_final.csv`.
fn final_table(s: &Section<'_>, report: &mut String) -> anyhow::Result<()> {
    let (sc, label, groups, out, base) = (s.sc, s.label, s.groups, &s.cfg.out, &s.base);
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
    Ok(())
}

/// The list of the section's figures and data files.
fn write_file_list(label: &str, report: &mut String) -> anyhow::Result<()> {
    writeln!(
        report,
        "Figures: `{label}_success_single.svg`, `{label}_success_multiple.svg`, `{label}_return_single.svg`, `{label}_return_multiple.svg` (Figs 4-6…4-8), `{label}_time.svg` (Fig 4-5), `{label}_outcomes.svg` (Fig 4-2), `{label}_terminal.svg` (Figs 4-3/4-4). Data: `{label}_runs.csv` (every run after every evaluated pass), `{label}_learning.csv`, `{label}_final.csv`, `{label}_maps.csv`.\n"
    )?;
    Ok(())
}
