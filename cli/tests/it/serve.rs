//! `wholearm serve`: JSON lines on stdin/stdout and on a localhost port, the scenario
//! found beside a saved policy, and refusals of its command line.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};

use serde_json::{json, Value};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
const DUAL: &str = "scenarios/dual_arm_large_box.ron";

fn serve(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_wholearm"));
    c.current_dir(ROOT).arg("serve").args(args);
    c
}

/// Sends `lines` on stdin, closes it, and returns the response lines.
fn exchange(args: &[&str], lines: &[String]) -> Vec<Value> {
    let mut child = serve(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        let mut stdin = child.stdin.take().unwrap();
        for l in lines {
            writeln!(stdin, "{l}").unwrap();
        }
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "serve failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object a line"))
        .collect()
}

#[test]
fn serve_answers_json_lines_on_stdin_and_goes_on_after_errors() {
    let lines = vec![
        json!({ "id": "a", "joints": vec![0.0f32; 6], "object": [0.0, 0.55, 0.0] }).to_string(),
        "{\"joints\": [0, 0, 0".to_string(),
        String::new(),
        "x".repeat(100_000),
        json!({ "id": 2, "reset": 3 }).to_string(),
        json!({ "id": 3, "step": true }).to_string(),
    ];
    let r = exchange(&["--policy", "base", "--scenario", DUAL], &lines);
    assert_eq!(r.len(), 5, "one answer per non-empty line: {r:?}");
    assert_eq!(r[0]["id"], json!("a"));
    assert_eq!(r[0]["ok"], json!(true));
    assert_eq!(
        r[0]["action"]["index"],
        json!(0),
        "the base policy's action"
    );
    assert_eq!(
        r[0]["action"]["joints"],
        json!(["+", "+", "+", "+", "+", "+"])
    );
    assert_eq!(r[0]["q"], Value::Null);
    assert_eq!(r[0]["verdict"]["closure"], json!(false));
    assert_eq!(r[1]["ok"], json!(false));
    assert!(r[2]["error"]["reason"].as_str().unwrap().contains("longer"));
    assert_eq!(r[3]["ok"], json!(true));
    assert_eq!(r[4]["stepped"], json!(0));
    assert_eq!(r[4]["episode"]["actions"], json!(1));
}

#[test]
fn a_saved_policy_is_served_with_the_scenario_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let sc = wholearm::scenario::Scenario::load(format!("{ROOT}/{DUAL}")).unwrap();
    let learner = sc.learner.build(&sc).unwrap();
    let policy = dir.path().join("policy.bin");
    wholearm::train::save_policy(&policy, &sc, &learner).unwrap();
    let p = policy.to_str().unwrap();
    // No config.ron beside it yet: the command asks for --scenario.
    let o = serve(&["--policy", p]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--scenario"));
    std::fs::write(dir.path().join("config.ron"), sc.to_ron_string()).unwrap();
    let r = exchange(
        &["--policy", p],
        &[json!({ "joints": vec![0.0f32; 6], "object": [0.0, 0.55, 0.0] }).to_string()],
    );
    assert_eq!(r[0]["ok"], json!(true));
    assert_eq!(r[0]["q"].as_array().unwrap().len(), sc.action_count());
}

#[test]
fn serve_listens_on_a_localhost_port_only() {
    let o = serve(&[
        "--policy",
        "base",
        "--scenario",
        DUAL,
        "--listen",
        "0.0.0.0:0",
    ])
    .output()
    .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("loopback"));
    let mut child = serve(&[
        "--policy",
        "base",
        "--scenario",
        DUAL,
        "--listen",
        "127.0.0.1:0",
    ])
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let mut banner = String::new();
    BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut banner)
        .unwrap();
    let addr = banner.trim().rsplit(' ').next().unwrap().to_string();
    // Two clients, each with a simulator of its own.
    let mut clients: Vec<(BufReader<TcpStream>, TcpStream)> = (0..2)
        .map(|_| {
            let s = TcpStream::connect(&addr).unwrap();
            (BufReader::new(s.try_clone().unwrap()), s)
        })
        .collect();
    for (k, (reader, writer)) in clients.iter_mut().enumerate() {
        writeln!(writer, "{}", json!({ "id": k, "reset": 10 * k })).unwrap();
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        let v: Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["id"], json!(k));
        assert_eq!(v["ok"], json!(true));
    }
    let _ = child.kill();
    let _ = child.wait();
}
