//! The `wholearm` binary: result files of `eval`, and clean refusals of bad scenarios.

use std::path::Path;
use std::process::{Command, Output};

fn wholearm(args: &[&str], extra: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(args)
        .args(extra)
        .output()
        .expect("wholearm runs")
}

#[test]
fn eval_writes_summary_json_and_episodes_csv() {
    let out = tempfile::tempdir().unwrap();
    let o = wholearm(
        &["eval", "scenarios/dual_arm_large_box.ron", "--out"],
        &[out.path()],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "eval failed: {stderr}");
    assert!(!stderr.contains("panicked"));

    let json: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.path().join("summary.json")).expect("summary.json"),
    )
    .expect("summary.json is JSON");
    for key in [
        "success_rate",
        "episodes",
        "failures",
        "mean_return",
        "mean_steps",
    ] {
        assert!(json.get(key).is_some(), "summary.json lacks {key}: {json}");
    }
    let f = &json["failures"];
    for key in ["timeout", "arms_touch", "too_far"] {
        assert!(f[key].is_u64(), "failures.{key}: {json}");
    }
    assert_eq!(json["episodes"], 100);
    let rate = json["success_rate"].as_f64().unwrap();
    let failed: u64 = ["timeout", "arms_touch", "too_far", "non_finite"]
        .iter()
        .map(|k| f[*k].as_u64().unwrap_or(0))
        .sum();
    assert!(
        (rate * 100.0 + failed as f64 - 100.0).abs() < 1e-9,
        "successes + failures ≠ 100: {json}"
    );
    assert!(json["mean_return"].as_f64().unwrap().is_finite());
    let mean_steps = json["mean_steps"].as_f64().unwrap();
    assert!((1.0..=35.0).contains(&mean_steps), "{json}");

    let csv = std::fs::read_to_string(out.path().join("episodes.csv")).expect("episodes.csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("point,start_x,start_y,start_theta,outcome,return,steps,final_x,final_y,final_theta,touchers")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 100);
    let mut counted = std::collections::HashMap::new();
    let mut steps_sum = 0.0;
    for (i, row) in rows.iter().enumerate() {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 11, "row {i}: {row}");
        // Touchers: `torso`, `r0`…, `l0`… joined by `+`; a goal has contacts.
        assert!(
            cols[10].is_empty()
                || cols[10]
                    .split('+')
                    .all(|t| t == "torso"
                        || t.len() == 2 && (t.starts_with('r') || t.starts_with('l'))),
            "row {i}: {row}"
        );
        if cols[4] == "goal" {
            assert!(!cols[10].is_empty(), "a goal without contacts: {row}");
        }
        assert_eq!(cols[0], i.to_string(), "rows in test-point order");
        for c in [1, 2, 3, 5, 7, 8, 9] {
            let v: f64 = cols[c].parse().unwrap_or_else(|_| panic!("row {i}: {row}"));
            assert!(v.is_finite(), "row {i}: {row}");
        }
        let steps: u32 = cols[6].parse().unwrap();
        steps_sum += steps as f64;
        *counted.entry(cols[4].to_string()).or_insert(0u64) += 1;
    }
    for (k, v) in &counted {
        match k.as_str() {
            "goal" => assert_eq!((rate * 100.0).round() as u64, *v),
            "timeout" | "arms_touch" | "too_far" => assert_eq!(f[k.as_str()], *v, "{k}"),
            other => panic!("unexpected outcome {other}"),
        }
    }
    assert!((steps_sum / 100.0 - mean_steps).abs() < 1e-9);
}

/// Writes `text` as `name` in a temp dir, runs `wholearm <cmd> <file>`, and checks a
/// clean refusal: non-zero exit, no panic, stderr naming the file and `needle`.
fn refuses(cmd: &str, name: &str, text: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let o = if cmd == "eval" {
        Command::new(env!("CARGO_BIN_EXE_wholearm"))
            .arg("eval")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap()
    } else {
        Command::new(env!("CARGO_BIN_EXE_wholearm"))
            .arg(cmd)
            .arg(&path)
            .output()
            .unwrap()
    };
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "{cmd} {name}: accepted; stderr {stderr}"
    );
    assert_ne!(
        o.status.code(),
        Some(101),
        "{cmd} {name}: exit code of a panic"
    );
    assert!(!stderr.contains("panicked"), "{cmd} {name}: {stderr}");
    assert!(
        stderr.contains(name),
        "{cmd} {name}: file not named: {stderr}"
    );
    assert!(
        stderr.contains(needle),
        "{cmd} {name}: no {needle:?} in {stderr}"
    );
    assert!(!out.exists(), "{cmd} {name}: wrote results");
}

fn bundled(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
            .join("scenarios")
            .join(name),
    )
    .unwrap()
}

/// Replaces the first `from` (on a line of its own text) with `to`; returns the text and
/// the 1-based line of the edit.
fn edit(text: &str, from: &str, to: &str) -> (String, usize) {
    let at = text.find(from).unwrap_or_else(|| panic!("no {from:?}"));
    let line = text[..at].matches('\n').count() + 1;
    (text.replacen(from, to, 1), line)
}

#[test]
fn syntax_error_is_refused_with_file_and_line() {
    let text = bundled("single_arm_small_box.ron");
    // A missing colon after a field name.
    let (bad, line) = edit(&text, "mass: 0.5,", "mass 0.5,");
    for cmd in ["eval", "check"] {
        refuses(
            cmd,
            "broken_syntax.ron",
            &bad,
            &format!("broken_syntax.ron:{line}:"),
        );
    }
}

#[test]
fn nan_is_refused_with_file_and_field() {
    let text = bundled("single_arm_small_box.ron");
    let (bad, _) = edit(&text, "mass: 0.5,", "mass: NaN,");
    for cmd in ["eval", "check"] {
        refuses(cmd, "nan_mass.ron", &bad, "object.mass");
    }
    let (bad, _) = edit(&text, "kp: 40.0", "kp: NaN");
    refuses("eval", "nan_gain.ron", &bad, "robot.links[1].kp");
}

#[test]
fn missing_file_is_refused_without_panic() {
    let o = wholearm(&["eval", "scenarios/no_such_scenario.ron"], &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("no_such_scenario.ron"), "{stderr}");
}

#[test]
fn unknown_policy_is_refused_without_panic() {
    let out = tempfile::tempdir().unwrap();
    let o = wholearm(
        &[
            "eval",
            "scenarios/single_arm_small_box.ron",
            "--policy",
            "greedy",
            "--out",
        ],
        &[out.path()],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("greedy"), "{stderr}");
}

#[test]
fn train_and_sweep_write_their_files_and_compare_both_time_out_semantics() {
    let out = tempfile::tempdir().unwrap();
    let short = [
        "--episodes",
        "2",
        "--region-starts",
        "2",
        "--eval-every",
        "1",
    ];
    let mut args = vec!["train", "scenarios/single_arm_small_box.ron", "--seed", "3"];
    args.extend(short);
    args.push("--out");
    let o = wholearm(&args, &[&out.path().join("t")]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The learned figures beside the base policy's.
    assert!(
        stdout.contains("base") && stdout.contains("success rate"),
        "{stdout}"
    );
    for f in [
        "policy.bin",
        "config.ron",
        "curve.csv",
        "train_episodes.csv",
        "summary.json",
        "episodes.csv",
        "curve_success.svg",
    ] {
        assert!(out.path().join("t").join(f).is_file(), "train wrote no {f}");
    }
    let curve = std::fs::read_to_string(out.path().join("t/curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 3, "a row per pass: {curve}");
    // Warm start from the saved policy, continuing the pass numbering.
    let policy = out.path().join("t/policy.bin");
    let t2 = out.path().join("t2");
    let mut args = vec![
        "train",
        "scenarios/single_arm_small_box.ron",
        "--seed",
        "3",
        "--first-pass",
        "2",
        "--init",
        policy.to_str().unwrap(),
        "--out",
        t2.to_str().unwrap(),
    ];
    args.extend(short);
    let o = wholearm(&args, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let curve = std::fs::read_to_string(t2.join("curve.csv")).unwrap();
    assert!(curve.lines().nth(1).unwrap().starts_with("3,"), "{curve}");
    // A sweep with both semantics: one folder each, both tables, the paired test.
    let mut args = vec![
        "sweep",
        "scenarios/single_arm_small_box.ron",
        "--seeds",
        "0..2",
        "--timeout",
        "both",
    ];
    args.extend(short);
    args.push("--out");
    let o = wholearm(&args, &[&out.path().join("s")]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("time-out failure") && stdout.contains("time-out truncate"),
        "{stdout}"
    );
    assert!(stdout.contains("truncate vs failure"), "{stdout}");
    for mode in ["failure", "truncate"] {
        let j: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("s").join(mode).join("sweep.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(j["timeout"], mode);
        assert_eq!(j["per_seed"].as_array().unwrap().len(), 2);
    }
    // `both` is for sweeps only.
    let o = wholearm(
        &[
            "train",
            "scenarios/single_arm_small_box.ron",
            "--timeout",
            "both",
            "--out",
        ],
        &[&out.path().join("x")],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("only `sweep`"));
}
