//! Profiling (Fig 4-1): seconds per SARSA episode with RBF features against tile
//! coding, whole episodes and the learner's share.

use std::fmt::Write as _;
use std::time::Instant;

use crate::plot::{line_chart_with, ChartOpts, Series};
use wholearm::eval::write_atomic;
use wholearm::learner::FeatureKind;
use wholearm::scenario::{Scenario, TrainingCase};
use wholearm::systems::Stage;
use wholearm::train::{case_starts, train_pass};

use super::groups::{load, table_grids, thesis_problem};
use super::report::verdict;
use super::ThesisConfig;

/// Fig 4-1: RBF against tile coding, single-arm, seconds per SARSA episode.
pub(super) fn rbf_section(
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
    let learner = spec.build(sc)?;
    let starts = vec![case_starts(sc, TrainingCase::Single)];
    let t0 = Instant::now();
    let pass = train_pass(sc, vec![learner], &starts, episodes, 7, 1)?;
    let n = pass.records.len().max(1) as f64;
    let times = &pass.times.0;
    let learner = times[Stage::Act as usize] + times[Stage::Learn as usize];
    Ok((t0.elapsed().as_secs_f64() / n, learner.as_secs_f64() / n))
}
