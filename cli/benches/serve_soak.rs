//! `cargo bench --bench serve_soak`: a soak of the policy server. Starts
//! `wholearm serve --policy base` on the dual-arm box on a localhost port and sends it
//! 100 000 requests one after another, as fast as it answers (a robot loop waits for
//! each answer): 70 % states to judge, 20 % simulator steps (a reset when an episode
//! ends), 10 % malformed lines. Prints requests/s and the latency percentiles, and
//! checks every answer is one JSON object with `ok`.
//!
//! `WHOLEARM_SOAK_REQUESTS` sets the count. Under `cargo test --all-targets` it is a
//! smoke run of 300 requests.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() -> anyhow::Result<()> {
    let filters: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    if !filters.is_empty() && !filters.iter().any(|f| "serve_soak".contains(f.as_str())) {
        return Ok(());
    }
    let smoke = !std::env::args().any(|a| a == "--bench");
    let requests: usize = std::env::var("WHOLEARM_SOAK_REQUESTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(if smoke { 300 } else { 100_000 });
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let mut child = Command::new(env!("CARGO_BIN_EXE_wholearm"))
        .current_dir(root)
        .args([
            "serve",
            "--policy",
            "base",
            "--scenario",
            "scenarios/dual_arm_large_box.ron",
            "--listen",
            "127.0.0.1:0",
        ])
        .stderr(Stdio::piped())
        .spawn()?;
    let mut banner = String::new();
    BufReader::new(child.stderr.take().expect("piped")).read_line(&mut banner)?;
    let addr = banner
        .trim()
        .rsplit(' ')
        .next()
        .ok_or_else(|| anyhow::anyhow!("no address in `{banner}`"))?
        .to_string();
    let result = soak(&addr, requests);
    let _ = child.kill();
    let _ = child.wait();
    let (secs, mut lat, kinds) = result?;
    lat.sort_by(f64::total_cmp);
    let pct = |p: f64| lat[((lat.len() - 1) as f64 * p).round() as usize] * 1e6;
    println!(
        "wholearm serve soak: {requests} requests ({} states, {} steps, {} resets, {} malformed) in {secs:.2} s",
        kinds[0], kinds[1], kinds[2], kinds[3]
    );
    println!(
        "  {:.0} requests/s; latency p50 {:.0} µs, p90 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        requests as f64 / secs,
        pct(0.5),
        pct(0.9),
        pct(0.99),
        pct(1.0)
    );
    Ok(())
}

/// Sends `n` requests to `addr`; the wall time, each request's latency (s) and the
/// count of each kind (state, step, reset, malformed).
fn soak(addr: &str, n: usize) -> anyhow::Result<(f64, Vec<f64>, [usize; 4])> {
    let stream = TcpStream::connect(addr)?;
    stream.set_nodelay(true)?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut writer = stream;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut lat = Vec::with_capacity(n);
    let mut kinds = [0usize; 4];
    let mut live = false;
    let mut line = String::new();
    let t0 = Instant::now();
    for i in 0..n {
        let roll = rng.random_range(0..10);
        let req = if roll < 7 {
            kinds[0] += 1;
            let j: Vec<f32> = (0..6).map(|_| rng.random_range(-0.2..1.6)).collect();
            let o = [rng.random_range(-0.3..0.3), rng.random_range(0.3..0.8), 0.0];
            serde_json::json!({ "id": i, "joints": j, "object": o }).to_string()
        } else if roll < 9 {
            if live {
                kinds[1] += 1;
                serde_json::json!({ "id": i, "step": true }).to_string()
            } else {
                kinds[2] += 1;
                serde_json::json!({ "id": i, "reset": rng.random_range(0..100) }).to_string()
            }
        } else {
            kinds[3] += 1;
            "{\"joints\": [1, 2, \"x\"], \"object\": nul".to_string()
        };
        let t = Instant::now();
        writer.write_all(req.as_bytes())?;
        writer.write_all(b"\n")?;
        line.clear();
        anyhow::ensure!(
            reader.read_line(&mut line)? > 0,
            "the server closed at request {i}"
        );
        lat.push(t.elapsed().as_secs_f64());
        let v: serde_json::Value = serde_json::from_str(&line)?;
        anyhow::ensure!(v["ok"].is_boolean(), "request {i}: {line}");
        if v.get("episode").is_some() {
            live = v["episode"]["done"] == serde_json::json!(false);
        }
    }
    Ok((t0.elapsed().as_secs_f64(), lat, kinds))
}
