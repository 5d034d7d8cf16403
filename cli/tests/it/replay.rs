//! `wholearm replay`: the three file types, eval's episode for a test point (its
//! `episodes.csv` row), and clean refusals.

use std::path::Path;
use std::process::{Command, Output};

fn wholearm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .args(args)
        .output()
        .expect("wholearm runs")
}

fn ok(o: &Output, what: &str) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{what}: {stderr}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// (outcome, return, steps) of every row of an `episodes.csv`.
fn eval_rows(dir: &Path) -> Vec<(String, f64, u32)> {
    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    csv.lines()
        .skip(1)
        .map(|row| {
            let c: Vec<&str> = row.split(',').collect();
            (
                c[4].to_string(),
                c[5].parse().unwrap(),
                c[6].parse().unwrap(),
            )
        })
        .collect()
}

/// The JSON data embedded in an HTML replay.
fn html_data(path: &Path) -> serde_json::Value {
    let html = std::fs::read_to_string(path).unwrap();
    let open = r#"<script type="application/json" id="replay-data">"#;
    let from = html.find(open).expect("embedded data") + open.len();
    let to = from + html[from..].find("</script>").unwrap();
    serde_json::from_str(&html[from..to]).unwrap()
}

/// Replays test point `point` as HTML and checks it against eval's row.
fn assert_replay_is_row(
    scenario: &str,
    policy: &str,
    point: usize,
    row: &(String, f64, u32),
    dir: &Path,
) {
    let html = dir.join(format!("point-{point}.html"));
    let p = point.to_string();
    ok(
        &wholearm(&[
            "replay",
            scenario,
            "--policy",
            policy,
            "--start",
            &p,
            "--out",
            html.to_str().unwrap(),
        ]),
        "replay",
    );
    let data = html_data(&html);
    assert_eq!(data["outcome"], row.0.as_str(), "point {point}");
    assert_eq!(data["actions"], row.2, "point {point}");
    let ret = data["ret"].as_f64().unwrap();
    assert!(
        (ret - row.1).abs() < 1e-4,
        "point {point}: return {ret} vs {}",
        row.1
    );
    let frames = data["frames"].as_array().unwrap();
    let last = frames.last().unwrap();
    assert_eq!(last["closure"], row.0 == "goal", "point {point}");
    assert_eq!(last["action_number"], row.2);
}

#[test]
fn replay_writes_html_svg_and_gif_and_is_evals_episode() {
    let dir = tempfile::tempdir().unwrap();
    let sc = "scenarios/dual_arm_large_box.ron";
    let eval = dir.path().join("eval");
    ok(
        &wholearm(&["eval", sc, "--out", eval.to_str().unwrap()]),
        "eval",
    );
    let rows = eval_rows(&eval);
    let goal = rows.iter().position(|r| r.0 == "goal").expect("a goal");
    let other = rows.iter().position(|r| r.0 != "goal").expect("a failure");
    for point in [goal, other] {
        assert_replay_is_row(sc, "base", point, &rows[point], dir.path());
    }
    // The filmstrip and the animation of the same episode.
    let p = goal.to_string();
    for (ext, magic) in [("svg", &b"<svg"[..]), ("gif", &b"GIF89a"[..])] {
        let out = dir.path().join(format!("goal.{ext}"));
        let stdout = ok(
            &wholearm(&["replay", sc, "--start", &p, "--out", out.to_str().unwrap()]),
            ext,
        );
        assert!(stdout.contains("goal after"), "{stdout}");
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.starts_with(magic), "{ext}");
    }
}

#[test]
fn replay_of_a_saved_policy_is_its_evals_episode() {
    let dir = tempfile::tempdir().unwrap();
    let sc = "scenarios/single_arm_small_box.ron";
    let run = dir.path().join("run");
    ok(
        &wholearm(&[
            "train",
            sc,
            "--episodes",
            "3",
            "--out",
            run.to_str().unwrap(),
        ]),
        "train",
    );
    let policy = run.join("policy.bin");
    let policy = policy.to_str().unwrap();
    let eval = dir.path().join("eval");
    ok(
        &wholearm(&[
            "eval",
            sc,
            "--policy",
            policy,
            "--out",
            eval.to_str().unwrap(),
        ]),
        "eval",
    );
    let rows = eval_rows(&eval);
    for point in [0, 45, 99] {
        assert_replay_is_row(sc, policy, point, &rows[point], dir.path());
    }
}

#[test]
fn replay_refuses_bad_arguments_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let sc = "scenarios/dual_arm_large_box.ron";
    let html = dir.path().join("x.html");
    let html = html.to_str().unwrap();
    let png = dir.path().join("x.png");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--out", png.to_str().unwrap()], ".html, .svg or .gif"),
        (
            vec!["--start", "100", "--out", html],
            "test points are 0 to 99",
        ),
        (
            vec!["--at", "0,0.02,0", "--out", html],
            "overlaps the torso",
        ),
        (
            vec!["--at", "0,3,0", "--out", html],
            "beyond the arm's reach",
        ),
        (vec!["--at", "0.1,0.4", "--out", html], "X,Y,THETA"),
        (
            vec!["--at", "0.1,nan,0", "--out", html],
            "not a finite number",
        ),
        (
            vec!["--at", "0.1,0.4,0", "--start", "3", "--out", html],
            "cannot be used with",
        ),
        (
            vec!["--at", "0.1,0.4,0", "--rotation", "1", "--out", html],
            "cannot be used with",
        ),
        (vec!["--policy", "nope.bin", "--out", html], "no such file"),
        (
            vec!["--out", dir.path().to_str().unwrap()],
            ".html, .svg or .gif",
        ),
        (vec!["--rotation", "inf", "--out", html], "finite"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["replay", sc];
        all.extend(&args);
        let o = wholearm(&all);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}: accepted");
        assert_ne!(o.status.code(), Some(101), "{args:?}: panicked: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{args:?}: no {needle:?} in {stderr}"
        );
    }
    assert!(!Path::new(html).exists(), "nothing written on refusal");
}
