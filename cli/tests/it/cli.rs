//! The `wholearm` binary: result files of `eval`, and clean refusals of bad scenarios.

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `wholearm` binary from the repository root with `args`, then `extra` paths.
pub fn wholearm(args: &[&str], extra: &[&Path]) -> Output {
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
        Some("point,start_x,start_y,start_theta,outcome,return,steps,final_x,final_y,final_theta,touchers,epsilon,holds,hold_displacement,hold_rotation,hold_failed_run,lifts,lift,squeeze_shift")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 100);
    let mut counted = std::collections::HashMap::new();
    let mut steps_sum = 0.0;
    for (i, row) in rows.iter().enumerate() {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols.len(), 19, "row {i}: {row}");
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
            // A goal's ε (> 0: in closure) and hold test (on by default).
            let eps: f64 = cols[11]
                .parse()
                .unwrap_or_else(|_| panic!("row {i}: {row}"));
            assert!(eps > 0.0 && eps.is_finite(), "row {i}: {row}");
            assert!(cols[12] == "true" || cols[12] == "false", "row {i}: {row}");
            for c in [13, 14] {
                let v: f64 = cols[c].parse().unwrap_or_else(|_| panic!("row {i}: {row}"));
                assert!(v >= 0.0, "row {i}: {row}");
            }
            *counted.entry(format!("holds {}", cols[12])).or_insert(0u64) += 1;
        } else {
            // Empty cells, never NaN, for an episode without a goal state.
            assert!(cols[11..].iter().all(|c| c.is_empty()), "row {i}: {row}");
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
    let held = counted.get("holds true").copied().unwrap_or(0);
    assert_eq!(
        json["holds"].as_u64(),
        Some(held),
        "summary.json holds: {json}"
    );
    let hold_rate = json["hold_rate"].as_f64().expect("hold_rate");
    assert!((hold_rate * 100.0 - held as f64).abs() < 1e-9, "{json}");
    assert!(hold_rate <= rate, "{json}");
    assert!(
        json["mean_epsilon"].as_f64().is_some_and(|e| e > 0.0),
        "{json}"
    );
    for (k, v) in &counted {
        match k.as_str() {
            "goal" => assert_eq!((rate * 100.0).round() as u64, *v),
            "holds true" | "holds false" => {}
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
    // A learner that diverges (a step of 10⁶, unbounded) fails the command, says where,
    // keeps every file but the policy, and leaves no earlier run's policy behind.
    std::fs::copy(&policy, t2.join("policy.bin")).unwrap();
    let mut args = vec!["train", "scenarios/single_arm_small_box.ron", "--seed", "3"];
    args.extend(short);
    args.extend(["--alpha", "1000000", "--no-adaptive-step", "--out"]);
    let o = wholearm(&args, &[&t2]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("diverged in pass"),
        "{stderr}"
    );
    for f in ["curve.csv", "summary.json", "episodes.csv"] {
        assert!(t2.join(f).is_file(), "a diverged train wrote no {f}");
    }
    assert!(
        !t2.join("policy.bin").exists(),
        "a stale policy.bin was kept"
    );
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

// ---------------------------------------------------------------------------------------
// Inputs that used to abort, hang or be taken wrongly

const SMALL_BOX: &str = "scenarios/single_arm_small_box.ron";
const DUAL_BOX: &str = "scenarios/dual_arm_large_box.ron";

fn manifest(path: &str) -> std::path::PathBuf {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).join(path)
}

/// Runs `wholearm` under a 4 GB address-space limit (so an input that tries to take all
/// memory fails fast instead of taking the machine), in `dir`.
fn wholearm_limited(dir: &Path, args: &[&str]) -> Output {
    Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 4000000; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_wholearm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("sh runs")
}

/// A clean refusal: exit code 1 (not a panic's 101, not a signal), no panic or
/// allocation failure, stderr containing every needle.
fn refused_cleanly(o: &Output, needles: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "not a clean refusal: {stderr}");
    for bad in ["panicked", "capacity overflow", "memory allocation"] {
        assert!(!stderr.contains(bad), "{stderr}");
    }
    for n in needles {
        assert!(stderr.contains(n), "no {n:?} in {stderr}");
    }
    stderr
}

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// A small valid policy file for `scenario` (2 tiles per dimension, one tiling), as
/// bytes: magic line, JSON header line, weights, checksum.
fn small_policy(scenario: &str) -> Vec<u8> {
    use wholearm::scenario::Scenario;
    let sc = Scenario::load(manifest(scenario)).unwrap();
    let mut spec = sc.learner.clone();
    spec.tiles = 2;
    spec.tilings = 1;
    let mut learner = spec.build(&sc).unwrap();
    learner.weights_mut()[3] = 0.5;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.bin");
    wholearm::train::save_policy(&path, &sc, &learner).unwrap();
    std::fs::read(path).unwrap()
}

/// `policy` with its header's feature layout edited by `edit`, the checksum made valid
/// again.
fn crafted_policy(policy: &[u8], edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let magic = b"WHOLEARM-POLICY 1\n".len();
    let body = &policy[..policy.len() - 8];
    let nl = magic + body[magic..].iter().position(|&b| b == b'\n').unwrap();
    let mut header: serde_json::Value = serde_json::from_slice(&body[magic..nl]).unwrap();
    edit(&mut header["learner"]["features"]);
    let mut out = body[..magic].to_vec();
    out.extend_from_slice(serde_json::to_string(&header).unwrap().as_bytes());
    out.extend_from_slice(&body[nl..]);
    let sum = fnv1a(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// An edit of a policy header's feature layout.
type LayoutEdit = dyn Fn(&mut serde_json::Value);

#[test]
fn crafted_policy_sizes_are_refused_before_anything_is_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let valid = small_policy(DUAL_BOX);
    let scenario = manifest(DUAL_BOX);
    let scenario = scenario.to_str().unwrap();
    // Each used to panic (`capacity overflow`, an overflowing multiplication) or abort;
    // with hashing the tilings were not bounded by the feature count.
    let cases: [(&str, Box<LayoutEdit>, &str); 4] = [
        (
            "hash.bin",
            Box::new(|f| f["hash_size"] = serde_json::json!(u64::MAX)),
            "declared hash_size",
        ),
        (
            "rbf.bin",
            Box::new(|f| {
                f["kind"] = serde_json::json!("Rbf");
                f["n"] = serde_json::json!(100);
            }),
            "RBF",
        ),
        (
            "tilings62.bin",
            Box::new(|f| {
                f["tilings"] = serde_json::json!(1u64 << 62);
                f["hash_size"] = serde_json::json!(4096);
            }),
            "declared tilings",
        ),
        (
            "tilings_ninth.bin",
            Box::new(|f| {
                f["tilings"] = serde_json::json!(u64::MAX / 9);
                f["hash_size"] = serde_json::json!(4096);
            }),
            "declared tilings",
        ),
    ];
    for (name, edit, needle) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, crafted_policy(&valid, edit)).unwrap();
        let t0 = std::time::Instant::now();
        let o = wholearm_limited(
            dir.path(),
            &[
                "eval",
                scenario,
                "--policy",
                path.to_str().unwrap(),
                "--out",
                "out",
            ],
        );
        refused_cleanly(&o, &[name, needle]);
        assert!(
            t0.elapsed().as_secs() < 30,
            "{name}: took {:?}",
            t0.elapsed()
        );
        assert!(!dir.path().join("out").exists(), "{name}: wrote results");
    }
}

#[test]
fn scenario_sizes_beyond_memory_are_refused_by_check_and_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    // test_region.grid 100 000 used to abort `check` (an 8 TB allocation).
    let huge = bundled("dual_arm_large_box.ron").replacen("grid: 10,", "grid: 100000,", 1);
    std::fs::write(dir.path().join("grid.ron"), huge).unwrap();
    let o = wholearm_limited(dir.path(), &["check", "grid.ron"]);
    refused_cleanly(&o, &["grid.ron", "test_region.grid", "at most 100"]);
    // --hash-size and --tilings go through the same bounds as the file.
    let scenario = manifest(DUAL_BOX);
    let scenario = scenario.to_str().unwrap();
    for (flag, value, field) in [
        ("--hash-size", "1000000000", "learner.hash_size"),
        ("--tilings", "100000000", "learner.tilings"),
    ] {
        for cmd in ["train", "sweep"] {
            let o = wholearm_limited(dir.path(), &[cmd, scenario, flag, value, "--out", "t"]);
            refused_cleanly(&o, &[field, "from the command line"]);
            assert!(!dir.path().join("t").exists());
        }
    }
}

#[test]
fn every_subcommand_bounds_threads_and_env_counts() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = manifest(SMALL_BOX);
    let s = scenario.to_str().unwrap();
    let cases: [&[&str]; 10] = [
        &["eval", s, "--threads", "10000"],
        &["run", s, "--threads", "10000"],
        &["bench", s, "--threads", "10000"],
        &["train", s, "--threads", "10000"],
        &["sweep", s, "--threads", "10000"],
        &["experiment", "thesis", "--threads", "10000"],
        &["run", s, "--envs", "1000000000"],
        &["bench", s, "--envs", "0"],
        &["run", s, "--envs-per-world", "1000000"],
        &["eval", s, "--envs-per-world", "0"],
    ];
    for args in cases {
        let o = wholearm_limited(dir.path(), args);
        let flag = args[args.len() - 2];
        refused_cleanly(&o, &[flag, "MAX_"]);
        assert!(o.stdout.is_empty(), "{args:?} ran");
    }
}

#[test]
fn bench_refuses_a_flatness_share_outside_0_to_1() {
    for bad in ["1.5", "0", "NaN"] {
        let o = wholearm(&["bench", SMALL_BOX, "--flat", bad], &[]);
        refused_cleanly(&o, &["--flat"]);
        assert!(o.stdout.is_empty(), "{bad}: measured before refusing");
    }
}

#[test]
fn run_with_zero_episodes_is_refused() {
    let o = wholearm(&["run", SMALL_BOX, "--episodes", "0"], &[]);
    refused_cleanly(&o, &["--episodes 0"]);
}

#[test]
fn run_names_the_policies_it_takes() {
    // A usage error (clap's exit status 2) that lists the spellings.
    let o = wholearm(&["run", SMALL_BOX, "--policy", "walk"], &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    for n in ["--policy", "walk", "base", "random"] {
        assert!(stderr.contains(n), "no {n:?} in {stderr}");
    }
}

#[test]
fn a_rotation_from_the_command_line_gets_the_start_overlap_check_of_the_file() {
    // Lying flat (rotation 0) the long rectangle clears the arm from a region centred at
    // (0.3, 0.41); turned a quarter turn it overlaps the upper arm, which the file's
    // rotation is refused for (tests/scenario_validation.rs). The flag must be too.
    let dir = tempfile::tempdir().unwrap();
    let text = bundled("dual_arm_long_rectangle.ron").replacen(
        "center: (0.0, 0.48)",
        "center: (0.3, 0.41)",
        1,
    );
    let path = dir.path().join("near_arm.ron");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let o = wholearm(
        &[
            "eval",
            path.to_str().unwrap(),
            "--rotation",
            "1.5707964",
            "--out",
        ],
        &[&out],
    );
    refused_cleanly(&o, &["near_arm.ron", "--rotation", "right link"]);
    assert!(!out.exists(), "evaluated anyway");
    // Negative angles are angles, not flags.
    let o = wholearm(&["check", path.to_str().unwrap()], &[]);
    assert!(o.status.success());
    let o = wholearm(
        &[
            "eval",
            path.to_str().unwrap(),
            "--rotation",
            "-1e9",
            "--out",
        ],
        &[&out],
    );
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("unexpected argument"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn outputs_are_checked_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a_file");
    std::fs::write(&file, "keep").unwrap();
    // eval --out FILE used to run the whole evaluation, print it, and then fail.
    for cmd in ["eval", "train", "sweep"] {
        let o = wholearm(&[cmd, SMALL_BOX, "--out"], &[&file]);
        refused_cleanly(&o, &["a_file", "not a folder"]);
        assert!(
            o.stdout.is_empty(),
            "{cmd} ran: {}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    let o = wholearm(&["experiment", "thesis", "--out"], &[&file]);
    refused_cleanly(&o, &["not a folder"]);
    // --json into a folder, or into a folder that does not exist.
    let missing = dir.path().join("no/such/folder/run.json");
    for json in [dir.path(), missing.as_path()] {
        for cmd in ["run", "bench"] {
            let o = wholearm(&[cmd, SMALL_BOX, "--json"], &[json]);
            refused_cleanly(&o, &["--json"]);
            assert!(o.stdout.is_empty(), "{cmd} ran");
        }
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
}

#[test]
fn a_missing_policy_file_is_named_as_missing() {
    let o = wholearm(
        &["eval", SMALL_BOX, "--policy", "runs/nowhere/policy.bin"],
        &[],
    );
    let stderr = refused_cleanly(&o, &["runs/nowhere/policy.bin", "no such file"]);
    assert!(!stderr.contains("not a policy file either"), "{stderr}");
    let o = wholearm(
        &["train", SMALL_BOX, "--init", "runs/nowhere/policy.bin"],
        &[],
    );
    refused_cleanly(&o, &["runs/nowhere/policy.bin", "no such file"]);
}

#[test]
fn a_file_error_gives_its_reason_once() {
    let o = wholearm(&["check", "scenarios/no_such_scenario.ron"], &[]);
    let stderr = refused_cleanly(&o, &["no_such_scenario.ron", "no such file"]);
    assert_eq!(
        stderr.to_lowercase().matches("no such file").count(),
        1,
        "the reason is repeated: {stderr}"
    );
}

#[test]
fn a_negative_seed_is_refused_as_a_seed() {
    for args in [
        &["eval", SMALL_BOX, "--seed", "-1"][..],
        &["train", SMALL_BOX, "--seed", "-1"][..],
        &["sweep", SMALL_BOX, "--seeds", "-1..3"][..],
    ] {
        let o = wholearm(args, &[]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(stderr.contains("non-negative"), "{args:?}: {stderr}");
        assert!(!stderr.contains("-- -1"), "{args:?}: {stderr}");
    }
}

#[test]
fn a_huge_name_is_not_printed_in_full() {
    let dir = tempfile::tempdir().unwrap();
    let name = "n".repeat(10 << 20);
    let text = bundled("single_arm_small_box.ron").replacen(
        "name: \"single_arm_small_box\"",
        &format!("name: \"{name}\""),
        1,
    );
    let path = dir.path().join("long_name.ron");
    std::fs::write(&path, text).unwrap();
    let o = wholearm(&["check"], &[&path]);
    refused_cleanly(&o, &["long_name.ron", "`name`", "256"]);
    assert!(o.stdout.len() + o.stderr.len() < 1000, "the name is echoed");
}

#[test]
fn a_closed_stdout_ends_quietly_and_the_results_are_still_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ev");
    for args in [
        vec!["check", SMALL_BOX],
        vec!["eval", SMALL_BOX, "--out", out.to_str().unwrap()],
        vec!["--help"],
    ] {
        // The reading end is closed before the command writes a byte: `| head -0`.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(env!("CARGO_BIN_EXE_wholearm"))
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
            .args(&args)
            .stdout(writer)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(o.status.success(), "{args:?}: {:?} {stderr}", o.status);
    }
    assert!(out.join("summary.json").is_file(), "eval lost its results");
}

#[test]
fn eval_names_a_saved_policy_sensibly_and_reports_the_k_it_used() {
    // A saved policy where `train` puts it, evaluated from a fresh folder with the
    // default output: not `runs/<scenario>-<scenario>-train-multiple`.
    let dir = tempfile::tempdir().unwrap();
    let trained = dir.path().join("runs/single_arm_small_box-train-multiple");
    std::fs::create_dir_all(&trained).unwrap();
    std::fs::write(trained.join("policy.bin"), small_policy(SMALL_BOX)).unwrap();
    let scenario = manifest(SMALL_BOX);
    let o = Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(dir.path())
        .args(["eval"])
        .arg(&scenario)
        .args([
            "--policy",
            "runs/single_arm_small_box-train-multiple/policy.bin",
            "--envs-per-world",
            "8",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir
        .path()
        .join("runs/single_arm_small_box-train-multiple-eval");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["policy"], "single_arm_small_box-train-multiple");
    // A saved policy is evaluated at the K asked for (8: exact).
    assert_eq!(json["envs_per_world"], 8, "{json}");
    assert_eq!(json["exact"], true, "{json}");
    // A fixed policy: K is capped by the 100 test points.
    let o = Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(dir.path())
        .args(["eval"])
        .arg(&scenario)
        .args(["--envs-per-world", "1000"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(
        &std::fs::read(
            dir.path()
                .join("runs/single_arm_small_box-base/summary.json"),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(json["envs_per_world"], 100, "{json}");
    // K = 100 gives up exactness, and says so.
    assert_eq!(json["exact"], false, "{json}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("not exact"), "{stderr}");
    // The labels say what is measured, and what `base` is.
    let stdout = String::from_utf8_lossy(&o.stdout);
    for label in [
        "mean discounted return",
        "mean actions",
        "base policy",
        "action 0",
    ] {
        assert!(stdout.contains(label), "no {label:?} in {stdout}");
    }
    for cmd in ["eval", "train"] {
        let help = wholearm(&[cmd, "--help"], &[]);
        assert!(
            String::from_utf8_lossy(&help.stdout).contains("action 0 at every decision"),
            "{cmd} --help does not say what `base` is"
        );
    }
}

#[test]
fn eval_with_noise_and_repeats_writes_each_points_probability() {
    let out = tempfile::tempdir().unwrap();
    let o = wholearm(
        &[
            "eval",
            "scenarios/single_arm_small_box.ron",
            "--noise",
            "scenarios/noise/moderate.ron",
            "--repeats",
            "3",
            "--out",
        ],
        &[out.path()],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("per test point (3 repeats)"), "{stdout}");
    assert!(stdout.contains("noise"), "{stdout}");
    let csv = std::fs::read_to_string(out.path().join("points.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 101, "a header and 100 points");
    assert!(rows[0].starts_with("point,x,y,episodes,goals,success_probability"));
    for row in &rows[1..] {
        let cols: Vec<&str> = row.split(',').collect();
        assert_eq!(cols[3], "3", "{row}");
        let p: f64 = cols[5].parse().unwrap();
        assert!((0.0..=1.0).contains(&p), "{row}");
    }
    let episodes = std::fs::read_to_string(out.path().join("episodes.csv")).unwrap();
    assert_eq!(episodes.lines().count(), 301);
    // `--noise off` and a missing noise file.
    let o = wholearm(
        &[
            "eval",
            "scenarios/single_arm_small_box.ron",
            "--noise",
            "off",
            "--out",
        ],
        &[out.path()],
    );
    assert!(o.status.success());
    let o = wholearm(
        &[
            "eval",
            "scenarios/single_arm_small_box.ron",
            "--noise",
            "nope.ron",
            "--out",
        ],
        &[out.path()],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope.ron"));
}

#[test]
fn trials_print_the_thesis_table_and_write_csv() {
    let out = tempfile::tempdir().unwrap();
    let o = wholearm(
        &[
            "trials",
            "scenarios/single_arm_small_box.ron",
            "--repeats",
            "2",
            "--out",
        ],
        &[out.path()],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("Table 4.3"), "{stdout}");
    assert!(
        stdout.contains("PR2 lifted") && stdout.contains("goal but dropped"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.path().join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 11);
    assert!(out.path().join("trials.json").is_file());
}
