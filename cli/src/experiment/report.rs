//! The report writer: the opening of `REPORT.md`, the claims table and the wall time
//! that close it, and how its numbers are written.

use std::fmt::Write as _;
use std::time::Instant;

use crate::stats::Estimate;

use super::ThesisConfig;

/// The report's opening: the command that reproduces it, the title and what the two
/// configurations are.
pub(super) fn write_intro(cfg: &ThesisConfig, out: &mut String) -> anyhow::Result<()> {
    writeln!(out, "Reproduce with `{}`.\n", cfg.command())?;
    writeln!(out, "# wholearm: the thesis's simulation experiments\n")?;
    writeln!(
        out,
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
    Ok(())
}

/// The claims table, one row per claim in the order they were made.
pub(super) fn write_claims(claims: &[String], out: &mut String) -> anyhow::Result<()> {
    writeln!(
        out,
        "\n## Claims\n\n| thesis claim | the thesis reported | measured here | verdict |\n|---|---|---|---|"
    )?;
    for c in claims {
        writeln!(out, "{c}")?;
    }
    Ok(())
}

/// The report's last line: the run's wall time and threads.
pub(super) fn write_wall_time(
    wall: Instant,
    cfg: &ThesisConfig,
    parts: &Parts,
    out: &mut String,
) -> anyhow::Result<()> {
    writeln!(
        out,
        "\nWall time of this run: {:.0} s on {} thread(s).",
        wall.elapsed().as_secs_f64(),
        wholearm::engine::resolve_threads(cfg.threads)
    )?;
    if !parts.0.is_empty() {
        writeln!(out, "\n| part of the run | wall time |\n|---|---|")?;
        for (name, secs) in &parts.0 {
            writeln!(out, "| {name} | {secs:.1} s |")?;
        }
    }
    Ok(())
}

/// The wall time of each part of the run, in order.
#[derive(Debug, Default)]
pub(super) struct Parts(Vec<(String, f64)>);

impl Parts {
    /// Records part `name`, begun at `since`.
    pub(super) fn lap(&mut self, name: &str, since: Instant) {
        self.0
            .push((name.to_string(), since.elapsed().as_secs_f64()));
    }
}

/// `mean ± ci95`, both scaled, with `digits` decimals.
pub(super) fn pm(e: &Estimate, scale: f64, digits: usize) -> String {
    format!("{:.digits$} ± {:.digits$}", scale * e.mean, scale * e.ci95)
}

/// A claims-table verdict.
pub(super) fn verdict(ok: bool) -> &'static str {
    if ok {
        "reproduced"
    } else {
        "not reproduced"
    }
}
