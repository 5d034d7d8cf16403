//! The rotated test (Tables 4.2/4.3 test π/4 and π/2): policies trained at rotation 0,
//! evaluated with the object turned, as `rotations.csv` and the report's table.

use std::fmt::Write as _;

use crate::stats::Estimate;
use wholearm::eval::{evaluate_base, Summary};
use wholearm::scenario::Scenario;
use wholearm::train::TrainRun;

use super::groups::Group;
use super::{ThesisConfig, ROTATIONS};

/// The header of `rotations.csv`.
pub(super) const CSV_HEADER: &str = "scenario,policy,rotation,seeds,success_mean,success_ci95,success_min,success_max,return_mean,return_ci95\n";

/// Rows of `rotations.csv` for one scenario: base and both configurations' policies
/// (thesis multiple case at the map grid; wholearm defaults) at every rotation.
pub(super) fn rotated_rows(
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
pub(super) fn rotation_section(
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
