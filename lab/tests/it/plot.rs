//! SVG output of `wholearm_lab::plot`: every figure kind writes a parseable SVG with its titles,
//! legend names and sensible tick labels.

use std::path::Path;

use wholearm_lab::plot::{
    line_chart, line_chart_with, outcome_panels, scatter_chart, terminal_poses, ChartOpts, Mark,
    OutcomePanel, Scene, Series,
};

/// The file's text, checked to be an SVG document.
fn svg(path: &Path) -> String {
    let s = std::fs::read_to_string(path).expect("figure written");
    assert!(
        s.trim_start().starts_with("<svg"),
        "not an SVG: {}",
        &s[..s.len().min(80)]
    );
    assert!(s.trim_end().ends_with("</svg>"));
    s
}

/// The contents of every `<text>` element with the given `text-anchor`, or all if `None`.
fn texts(svg: &str, anchor: Option<&str>) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter(|t| {
            anchor
                .is_none_or(|a| t[..t.find('>').unwrap()].contains(&format!("text-anchor=\"{a}\"")))
        })
        .map(|t| {
            t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()]
                .trim()
                .to_string()
        })
        .collect()
}

/// X tick labels: numeric, centred text.
fn x_ticks(svg: &str) -> Vec<f64> {
    texts(svg, Some("middle"))
        .iter()
        .filter_map(|t| t.parse().ok())
        .collect()
}

fn series(name: &str, xs: impl IntoIterator<Item = f64>, f: impl Fn(f64) -> f64) -> Series {
    let points: Vec<_> = xs.into_iter().map(|x| (x, f(x))).collect();
    let spread = Some(points.iter().map(|p| 0.1 * p.1.abs() + 0.5).collect());
    Series {
        name: name.into(),
        points,
        spread,
    }
}

#[test]
fn line_chart_has_titles_legend_and_integer_ticks() {
    let dir = tempfile::tempdir().unwrap();
    for n in [3, 7, 50] {
        let path = dir.path().join(format!("passes{n}.svg"));
        let s = [
            series(
                "greedy (±95% CI over 10 seeds)",
                (1..=n).map(f64::from),
                |x| 10.0 / x,
            ),
            series("random", (1..=n).map(f64::from), |x| 0.3 * x),
        ];
        line_chart(&path, "Steps to goal", "pass", "steps", &s).unwrap();
        let doc = svg(&path);
        let all = texts(&doc, None);
        for want in [
            "Steps to goal",
            "pass",
            "steps",
            "greedy (±95% CI over 10 seeds)",
            "random",
        ] {
            assert!(
                all.iter().any(|t| t == want),
                "missing text {want:?} in {all:?}"
            );
        }
        let xt = x_ticks(&doc);
        assert!((3..=13).contains(&xt.len()), "x ticks {xt:?}");
        assert!(
            xt.iter().all(|x| x.fract() == 0.0),
            "fractional x tick in {xt:?}"
        );
        let labels = texts(&doc, Some("middle"));
        assert!(
            !labels.iter().any(|t| t.contains('.')),
            "decimal x label in {labels:?}"
        );
    }
}

#[test]
fn non_integer_x_gets_fractional_ticks() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frac.svg");
    let s = [series("a", (0..=4).map(|i| 0.25 * f64::from(i)), |x| x * x)];
    line_chart(&path, "t", "x", "y", &s).unwrap();
    assert!(x_ticks(&svg(&path)).iter().any(|x| x.fract() != 0.0));
}

#[test]
fn log_y_bands_and_fixed_range() {
    let dir = tempfile::tempdir().unwrap();
    let s = [
        series("fast (±1 sd)", (1..=20).map(f64::from), |x| 1000.0 / x),
        series("with zeros", (0..=20).map(f64::from), |x| x - 5.0),
    ];
    let path = dir.path().join("log.svg");
    let opts = ChartOpts {
        log_y: true,
        bands: true,
        ..Default::default()
    };
    line_chart_with(&path, "Log chart", "pass", "steps", &s, &opts).unwrap();
    let doc = svg(&path);
    assert!(doc.contains("<polygon"), "bands drawn as polygons");
    let all = texts(&doc, None);
    for want in ["Log chart", "fast (±1 sd)", "with zeros", "10", "100"] {
        assert!(
            all.iter().any(|t| t == want),
            "missing text {want:?} in {all:?}"
        );
    }

    let path = dir.path().join("range.svg");
    let opts = ChartOpts {
        y_range: Some((0.0, 50.0)),
        ..Default::default()
    };
    line_chart_with(&path, "Clipped", "pass", "steps", &s, &opts).unwrap();
    svg(&path);

    let bad = ChartOpts {
        log_y: true,
        y_range: Some((-1.0, 10.0)),
        ..Default::default()
    };
    assert!(line_chart_with(&path, "Bad", "x", "y", &s, &bad).is_err());
}

#[test]
fn empty_inputs_do_not_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    // Empty series lists write an empty chart.
    line_chart(&p("a.svg"), "Empty", "x", "y", &[]).unwrap();
    assert!(texts(&svg(&p("a.svg")), None).iter().any(|t| t == "Empty"));
    let opts = ChartOpts {
        log_y: true,
        bands: true,
        ..Default::default()
    };
    let empty = Series {
        name: "none".into(),
        points: vec![],
        spread: Some(vec![]),
    };
    line_chart_with(&p("b.svg"), "Empty", "x", "y", &[empty], &opts).unwrap();
    svg(&p("b.svg"));
    scatter_chart(&p("c.svg"), "Empty", &[]).unwrap();
    svg(&p("c.svg"));
    terminal_poses(&p("d.svg"), "Empty", &scene(), &[]).unwrap();
    svg(&p("d.svg"));
    // No panels is an error.
    assert!(outcome_panels(&p("e.svg"), "Empty", &[]).is_err());
}

fn scene() -> Scene {
    let arm = |s: f64| {
        vec![
            ((0.2 * s, 0.0), (0.45 * s, 0.25), 0.04),
            ((0.45 * s, 0.25), (0.3 * s, 0.5), 0.03),
        ]
    };
    Scene {
        torso_center: (0.0, -0.1),
        torso_half_extents: (0.2, 0.1),
        arms: vec![arm(-1.0), arm(1.0)],
        region_center: (0.0, 0.6),
        region_size: 0.4,
    }
}

#[test]
fn terminal_poses_and_scatter_write_legends() {
    let dir = tempfile::tempdir().unwrap();
    let s = [
        Series {
            name: "goal poses".into(),
            points: vec![(0.0, 0.3), (0.05, 0.32)],
            spread: None,
        },
        Series {
            name: "failures".into(),
            points: vec![(0.9, 1.2)],
            spread: None,
        },
    ];
    let path = dir.path().join("poses.svg");
    terminal_poses(&path, "Terminal poses", &scene(), &s).unwrap();
    let all = texts(&svg(&path), None);
    for want in [
        "Terminal poses",
        "goal poses",
        "failures",
        "robot",
        "test region",
        "x (m)",
        "y (m)",
    ] {
        assert!(
            all.iter().any(|t| t == want),
            "missing text {want:?} in {all:?}"
        );
    }
    let path = dir.path().join("scatter.svg");
    scatter_chart(&path, "Scatter", &s).unwrap();
    let all = texts(&svg(&path), None);
    assert!(["Scatter", "goal poses", "failures"]
        .iter()
        .all(|w| all.iter().any(|t| t == w)));
}

#[test]
fn outcome_panels_name_every_mark() {
    let dir = tempfile::tempdir().unwrap();
    let marks = [
        Mark::Goal,
        Mark::Timeout,
        Mark::ArmsTouch,
        Mark::TooFar,
        Mark::Other,
    ];
    let panel = |title: &str, shift: f64| OutcomePanel {
        title: title.into(),
        points: (0..25)
            .map(|i| {
                (
                    (0.1 * f64::from(i % 5) + shift, 0.1 * f64::from(i / 5)),
                    marks[i as usize % 5],
                )
            })
            .collect(),
        training_starts: vec![(0.2, 0.2), (0.3 + shift, 0.1)],
    };
    let path = dir.path().join("outcomes.svg");
    outcome_panels(
        &path,
        "Outcomes",
        &[panel("after 1 pass", 0.0), panel("after 50 passes", 0.5)],
    )
    .unwrap();
    let all = texts(&svg(&path), None);
    let names = [
        "Outcomes",
        "after 1 pass",
        "after 50 passes",
        "training start",
    ];
    for want in names.into_iter().chain(marks.map(Mark::label)) {
        assert!(
            all.iter().any(|t| t == want),
            "missing text {want:?} in {all:?}"
        );
    }
}
