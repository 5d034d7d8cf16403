//! The figures: the learning curves (Figs 4-5 … 4-8) and what the outcome and
//! terminal-pose figures draw.

use crate::plot::{line_chart_with, ChartOpts, Mark, Scene, Series};
use crate::stats::Estimate;
use wholearm::components::Outcome;
use wholearm::scenario::{Scenario, TrainingCase};

use super::groups::{Config, Group};
use super::tables::Section;

/// Figs 4-5 … 4-8: success, return and time against passes, one line per n, bands.
pub(super) fn learning_figures(sec: &Section<'_>) -> anyhow::Result<()> {
    let (sc, label, groups, base, cfg) = (sec.sc, sec.label, sec.groups, &sec.base, sec.cfg);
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

/// How an outcome is drawn in the outcome maps.
pub(super) fn mark(o: Outcome) -> Mark {
    match o {
        Outcome::Goal => Mark::Goal,
        Outcome::Timeout => Mark::Timeout,
        Outcome::ArmsTouch => Mark::ArmsTouch,
        Outcome::TooFar => Mark::TooFar,
        Outcome::NonFinite => Mark::Other,
    }
}

/// The robot at its zero pose and the test region, for the terminal-pose figures.
pub(super) fn scene(sc: &Scenario) -> Scene {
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
