//! Where grasps end (Figs 4-2 … 4-4): per test point the outcome of seed 0's policy and
//! the share of seeds succeeding (`{label}_maps.csv`, `{label}_outcomes.svg`), where the
//! object is at the end of successful grasps (`{label}_terminal.svg`), the report's
//! table of closing contacts and displacement, and the torso-contact claim.

use std::fmt::Write as _;

use crate::plot::{outcome_panels, terminal_poses, OutcomePanel, Series};
use wholearm::components::{Outcome, TORSO_BIT};
use wholearm::engine::EpisodeRecord;
use wholearm::eval::write_atomic;
use wholearm::scenario::{Scenario, TrainingCase};
use wholearm::train::case_starts;

use super::figures::{mark, scene};
use super::groups::{map_grid, Config};
use super::report::verdict;
use super::tables::Section;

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

/// What the maps, the figures and the table collect, one policy after another.
struct GraspMaps<'a> {
    sc: &'a Scenario,
    /// `{label}_maps.csv`.
    csv: String,
    /// The outcome figure's panels.
    panels: Vec<OutcomePanel>,
    /// The terminal-pose figure's series.
    terminal: Vec<Series>,
    /// The report's table.
    rows: Vec<GraspRow>,
}

impl<'a> GraspMaps<'a> {
    fn new(sc: &'a Scenario) -> GraspMaps<'a> {
        GraspMaps {
            sc,
            csv: String::from(
                "policy,point,start_x,start_y,outcome_seed0,final_x_seed0,final_y_seed0,touchers_seed0,success_share\n",
            ),
            panels: Vec::new(),
            terminal: Vec::new(),
            rows: Vec::new(),
        }
    }

    /// Adds the policy `name`: every seed's records (`runs`, seed 0 first), and the
    /// training starts its panel marks.
    fn add(
        &mut self,
        name: &str,
        runs: Vec<&[EpisodeRecord]>,
        starts: Vec<[f32; 3]>,
    ) -> anyhow::Result<()> {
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
                self.csv,
                "{name},{i},{},{},{},{},{},{},{share}",
                r.start[0],
                r.start[1],
                r.outcome.as_str(),
                r.final_pose[0],
                r.final_pose[1],
                wholearm::components::touchers_name(r.touchers)
            )?;
        }
        self.panels.push(OutcomePanel {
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
        self.terminal.push(Series {
            name: format!("{name}: object at the end of successful grasps"),
            points: first
                .iter()
                .filter(|r| r.outcome == Outcome::Goal)
                .map(|r| (r.final_pose[0] as f64, r.final_pose[1] as f64))
                .collect(),
            spread: None,
        });
        if let Some(row) = grasp_row(self.sc, name, &runs) {
            self.rows.push(row);
        }
        Ok(())
    }
}

/// Over every seed's successful grasps: the torso in the closing contact set,
/// displacement and where they end (`None` without a successful grasp).
fn grasp_row(sc: &Scenario, name: &str, runs: &[&[EpisodeRecord]]) -> Option<GraspRow> {
    let goals: Vec<&EpisodeRecord> = runs
        .iter()
        .flat_map(|recs| recs.iter())
        .filter(|r| r.outcome == Outcome::Goal)
        .collect();
    if goals.is_empty() {
        return None;
    }
    let k = goals.len() as f64;
    let torso = goals.iter().filter(|r| r.touchers & TORSO_BIT != 0).count() as f64 / k;
    let moved = goals
        .iter()
        .map(|r| ((r.final_pose[0] - r.start[0]).hypot(r.final_pose[1] - r.start[1])) as f64)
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
    Some(GraspRow {
        name: name.to_string(),
        grasps: goals.len(),
        torso,
        moved,
        closer,
        final_y,
        outside,
        sets: closing_sets(&goals, k),
    })
}

/// The three most frequent closing contact sets of `goals` (`k` of them) with their
/// shares.
fn closing_sets(goals: &[&EpisodeRecord], k: f64) -> String {
    let mut sets: Vec<(u16, usize)> = Vec::new();
    for r in goals {
        match sets.iter_mut().find(|s| s.0 == r.touchers) {
            Some(s) => s.1 += 1,
            None => sets.push((r.touchers, 1)),
        }
    }
    sets.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    sets.iter()
        .take(3)
        .map(|(m, c)| {
            format!(
                "{} {:.0} %",
                wholearm::components::touchers_name(*m),
                100.0 * *c as f64 / k
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Figs 4-2 … 4-4, the table of where grasps end and the torso-contact claim: the base
/// policy (`base`, its records), the thesis configuration at the map grid (both cases)
/// and the wholearm defaults.
pub(super) fn grasp_section(
    sec: &Section<'_>,
    base: &[EpisodeRecord],
    report: &mut String,
    claims: &mut Vec<String>,
) -> anyhow::Result<()> {
    let (sc, label, groups) = (sec.sc, sec.label, sec.groups);
    let n0 = map_grid(sc, sec.grids);
    let thesis = |case| {
        groups
            .iter()
            .find(|g| g.config == Config::Thesis && g.case == case && g.n == n0)
    };
    let mut maps = GraspMaps::new(sc);
    maps.add("base", vec![base], Vec::new())?;
    for case in [TrainingCase::Single, TrainingCase::Multiple] {
        if let Some(g) = thesis(case) {
            let runs: Vec<&[EpisodeRecord]> = g.runs.iter().map(|r| r.records.as_slice()).collect();
            maps.add(
                &format!("thesis {} n={n0}", case.name()),
                runs,
                case_starts(sc, case),
            )?;
        }
    }
    if let Some(w) = sec.wholearm() {
        let runs: Vec<&[EpisodeRecord]> = w.runs.iter().map(|r| r.records.as_slice()).collect();
        maps.add("wholearm defaults", runs, Vec::new())?;
    }
    write_maps(sec, &maps)?;
    write_grasp_table(&maps.rows, n0, report)?;
    if let Some(claim) = torso_claim(sc, label, n0, &maps.rows) {
        claims.push(claim);
    }
    Ok(())
}

/// `{label}_maps.csv`, `{label}_outcomes.svg` and `{label}_terminal.svg`.
fn write_maps(sec: &Section<'_>, maps: &GraspMaps<'_>) -> anyhow::Result<()> {
    let (sc, label, out) = (sec.sc, sec.label, &sec.cfg.out);
    write_atomic(&out.join(format!("{label}_maps.csv")), maps.csv.as_bytes())?;
    outcome_panels(
        &out.join(format!("{label}_outcomes.svg")),
        &format!(
            "{}: outcome from each test point (seed 0; stars: training starts)",
            sc.name
        ),
        &maps.panels,
    )?;
    terminal_poses(
        &out.join(format!("{label}_terminal.svg")),
        &format!(
            "{}: object at the end of successful grasps (seed 0), robot at its zero pose",
            sc.name
        ),
        &scene(sc),
        &maps.terminal,
    )?;
    Ok(())
}

/// The report's table of where grasps end, thesis configuration at n = `n0`.
fn write_grasp_table(rows: &[GraspRow], n0: usize, report: &mut String) -> anyhow::Result<()> {
    writeln!(
        report,
        "### Where grasps end\n\nOver every seed's successful grasps (thesis configuration at n = {n0}; the torso's front face is y = 0; contact owners: `torso`, `r0`…`r2` right upper arm to wrist, `l0`…`l2` left):\n\n| policy | grasps | torso in the closing contacts | most frequent closing contact sets | mean displacement (m) | end nearer the torso than the start | mean final y (m) | end outside the test region |\n|---|---|---|---|---|---|---|---|"
    )?;
    for g in rows {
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
    Ok(())
}

/// The robot pushes the object into its torso to use it as a contact: the thesis
/// multiple case's row (`None` without one).
fn torso_claim(sc: &Scenario, label: &str, n0: usize, rows: &[GraspRow]) -> Option<String> {
    let g = rows
        .iter()
        .find(|r| r.name.starts_with("thesis multiple"))?;
    Some(format!(
        "| {}: the robot pushes the object into its torso to use it as a contact | successful grasps end close together, the object moved to the torso (Figs 4-3, 4-4){} | thesis multiple case, n = {n0}, all seeds: torso in the closing contact set of {:.0} % of successful grasps (most frequent sets: {}); mean displacement {:.3} m; {:.0} % end nearer the torso; {:.0} % end outside the test region | {} |",
        sc.name,
        if label == "single" { "; single-arm grasps mostly end outside the test region" } else { "" },
        100.0 * g.torso,
        g.sets,
        g.moved,
        100.0 * g.closer,
        100.0 * g.outside,
        verdict(g.torso > 0.5 && g.closer > 0.5)
    ))
}
