//! `wholearm trials` over a sweep's folder: every seed's policy on the same random
//! streams, the per-seed files and the summary over seeds agreeing with them.

use std::path::Path;
use std::process::Output;

use crate::cli::wholearm;

fn ok(o: &Output) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A clean refusal (exit code 1, no panic) whose message holds every needle.
fn refused(o: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "not a clean refusal: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "no {n:?} in {stderr}");
    }
}

/// The rows of a CSV file as maps from column name to cell.
fn rows(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), head.len(), "{l}");
            head.iter()
                .cloned()
                .zip(cells.iter().map(|c| c.to_string()))
                .collect()
        })
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

#[test]
fn trials_over_a_sweep_folder_summarise_every_seed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The single-arm box with a 3 × 3 test grid: the sweep's own evaluation is short.
    let scenario = d.join("single_arm_small_box.ron");
    let text = std::fs::read_to_string(
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(SMALL_BOX),
    )
    .unwrap();
    let (at, end) = text
        .match_indices("grid:")
        .map(|(i, m)| i + m.len())
        .find_map(|at| {
            let end = at + text[at..].find(',')?;
            text[at..end].trim().parse::<u32>().ok().map(|_| (at, end))
        })
        .expect("the scenario has a test grid");
    std::fs::write(&scenario, format!("{} 3{}", &text[..at], &text[end..])).unwrap();
    let sweep = d.join("sweep");
    ok(&wholearm(
        &["sweep"],
        &[
            &scenario,
            Path::new("--seeds"),
            Path::new("0..2"),
            Path::new("--episodes"),
            Path::new("2"),
            Path::new("--eval-every"),
            Path::new("0"),
            Path::new("--out"),
            &sweep,
        ],
    ));
    let trials = |policy: &Path, out: &Path| {
        wholearm(
            &["trials"],
            &[
                &scenario,
                Path::new("--trials"),
                Path::new(TRIALS),
                Path::new("--repeats"),
                Path::new("2"),
                Path::new("--relative"),
                Path::new("--policy"),
                policy,
                Path::new("--out"),
                out,
            ],
        )
    };
    let out = d.join("t");
    let stdout = ok(&trials(&sweep, &out));
    assert!(stdout.contains("2 seeds"), "{stdout}");
    assert!(stdout.contains("/2 seeds"), "{stdout}");
    assert!(
        stdout.contains("mean ± 95 % CI over 2 seeds") && stdout.contains("PR2 agreement"),
        "{stdout}"
    );
    assert!(
        stdout.contains("thesis sim") && stdout.contains("PR2 lifted"),
        "{stdout}"
    );
    let summary = rows(&out.join("trials_seeds.csv"));
    assert_eq!(summary.len(), 10, "one row per trial");
    let per_seed: Vec<_> = (0..2)
        .map(|s| rows(&out.join(format!("seed-{s}/trials.csv"))))
        .collect();
    for (i, row) in summary.iter().enumerate() {
        assert_eq!(row["seeds"], "2");
        assert_eq!(row["refused"], "");
        let mine: Vec<_> = per_seed.iter().map(|rs| &rs[i]).collect();
        assert!(mine.iter().all(|r| r["trial"] == row["trial"]));
        let goals = mine.iter().filter(|r| r["outcome"] == "goal").count();
        assert_eq!(num(&row["nominal_goals"]) as usize, goals, "{row:?}");
        assert!(
            num(&row["nominal_held"]) <= num(&row["nominal_goals"]),
            "{row:?}"
        );
        for (col, of) in [("p_goal", "success_probability"), ("hold", "hold_rate")] {
            let v: Vec<f64> = mine.iter().map(|r| num(&r[of])).collect();
            let mean = v.iter().sum::<f64>() / 2.0;
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(
                (num(&row[&format!("{col}_mean")]) - mean).abs() < 1e-4,
                "{row:?}"
            );
            assert!(
                (num(&row[&format!("{col}_min")]) - min).abs() < 1e-4,
                "{row:?}"
            );
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trials_seeds.json")).unwrap())
            .unwrap();
    assert_eq!(json["seeds"], serde_json::json!([0, 1]));
    assert_eq!(json["trials"].as_array().unwrap().len(), 10);
    assert_eq!(json["per_seed"].as_array().unwrap().len(), 2);
    assert_eq!(json["pr2_agreement"]["n"], 2);

    // A train-style folder (policy.bin directly) is that one policy: today's output, and
    // the same episodes as its seed's run in the sweep (the same random streams).
    let one = d.join("one");
    let stdout = ok(&trials(&sweep.join("seed-1"), &one));
    assert!(stdout.contains("goal but dropped"), "{stdout}");
    assert!(!one.join("trials_seeds.csv").exists());
    assert_eq!(
        std::fs::read_to_string(one.join("trials.csv")).unwrap(),
        std::fs::read_to_string(out.join("seed-1/trials.csv")).unwrap()
    );

    // Seeds in numeric order, not lexical: seed-10 after seed-9.
    let order = d.join("order");
    for (from, to) in [(0, 10), (1, 9)] {
        std::fs::create_dir_all(order.join(format!("seed-{to}"))).unwrap();
        std::fs::copy(
            sweep.join(format!("seed-{from}/policy.bin")),
            order.join(format!("seed-{to}/policy.bin")),
        )
        .unwrap();
    }
    let out2 = d.join("t2");
    ok(&trials(&order, &out2));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("trials_seeds.json")).unwrap())
            .unwrap();
    assert_eq!(json["seeds"], serde_json::json!([9, 10]));
    assert_eq!(
        std::fs::read_to_string(out2.join("seed-10/trials.csv")).unwrap(),
        std::fs::read_to_string(out.join("seed-0/trials.csv")).unwrap()
    );

    // A folder without policies is refused, named, with what was expected.
    let empty = d.join("no_policies_here");
    std::fs::create_dir(&empty).unwrap();
    let o = trials(&empty, &d.join("x"));
    refused(&o, &["no_policies_here", "policy.bin", "seed-N/policy.bin"]);
    // ... and so is a seed folder without its policy.
    std::fs::create_dir(empty.join("seed-4")).unwrap();
    let o = trials(&empty, &d.join("x"));
    refused(&o, &["seed-4", "no policy.bin"]);
    assert!(!d.join("x").join("trials_seeds.csv").exists());
}

const SMALL_BOX: &str = "scenarios/single_arm_small_box.ron";
const TRIALS: &str = "scenarios/trials/single_arm_small_box.ron";
