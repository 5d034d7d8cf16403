//! `wholearm serve`: the JSON-lines policy server ([`wholearm::serve`]) on stdin/stdout
//! or on a localhost TCP port.

use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::Args;

use wholearm::scenario::Scenario;
use wholearm::serve::{Server, ServerPolicy};

use super::{load, parse_seed, saved_policy};

/// The longest request line read, bytes: longer lines are answered with an error
/// without being held in memory.
pub const MAX_LINE: usize = 64 * 1024;

/// `serve` arguments.
#[derive(Args, Debug)]
#[command(after_help = "One JSON object a line in, one a line out. A state: \
    {\"joints\": [6 angles, rad: right shoulder, elbow, wrist, then left; each arm's \
    hugging direction positive], \"object\": [x, y, theta]} (torso frame, m, rad): the \
    answer is the policy's greedy action (index and +/0/- per joint), the joint targets, \
    the Q-values and the simulator's verdict (contacts with owners, closure, \
    Ferrari-Canny epsilon, reward, terminal and why). {\"reset\": I} (a test point) or \
    {\"reset\": [x, y, theta]} starts the server's own simulator on an episode, \
    {\"step\": true} (or an action index) steps it to its next decision; a state with \
    \"step\" sets the simulator to that state first. \"id\" is echoed. Errors name the \
    field and the server goes on. The protocol in full: the docs of wholearm::serve \
    (src/front/serve.rs).")]
pub struct ServeArgs {
    /// Policy: `base` or a saved policy file (`policy.bin` of `train`).
    #[arg(long)]
    pub policy: String,
    /// Scenario file (default: the `config.ron` that `train` wrote beside the policy).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Serve on this localhost TCP address (e.g. `127.0.0.1:7070`; one simulator per
    /// connection) instead of stdin/stdout.
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Seed of the simulator's random streams (a non-negative integer).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true, value_parser = parse_seed)]
    pub seed: u64,
}

/// `wholearm serve`.
pub fn serve(a: ServeArgs) -> anyhow::Result<()> {
    let (sc, policy) = setup(&a)?;
    let server = Server::new(&sc, policy.clone(), a.seed)?;
    match a.listen {
        None => {
            let stdin = std::io::stdin();
            let stdout = std::io::stdout();
            serve_stream(server, stdin.lock(), stdout.lock())
        }
        Some(addr) => {
            anyhow::ensure!(
                addr.ip().is_loopback(),
                "--listen {addr}: not a loopback address (the server has no authentication; \
                 serve on 127.0.0.1 or ::1)"
            );
            let listener = TcpListener::bind(addr)
                .map_err(|e| anyhow::anyhow!("--listen {addr}: cannot listen: {e}"))?;
            let local = listener.local_addr()?;
            let _ = writeln!(std::io::stderr(), "wholearm serve: listening on {local}");
            drop(server);
            for conn in listener.incoming() {
                let Ok(conn) = conn else { continue };
                // A connection that cannot get a simulator is closed; the others go on.
                match Server::new(&sc, policy.clone(), a.seed) {
                    Ok(server) => {
                        std::thread::spawn(move || {
                            let _ = serve_connection(server, conn);
                        });
                    }
                    Err(e) => {
                        let _ = writeln!(std::io::stderr(), "wholearm serve: {e}");
                    }
                }
            }
            Ok(())
        }
    }
}

/// The scenario and policy of the command line.
fn setup(a: &ServeArgs) -> anyhow::Result<(Scenario, ServerPolicy)> {
    let scenario = match &a.scenario {
        Some(p) => p.clone(),
        None if a.policy == "base" => {
            anyhow::bail!("--policy base needs --scenario (a scenario file)")
        }
        None => {
            let beside = Path::new(&a.policy).with_file_name("config.ron");
            anyhow::ensure!(
                beside.is_file(),
                "--policy {}: no config.ron beside it; pass --scenario",
                a.policy
            );
            beside
        }
    };
    let sc = load(&scenario)?;
    let policy = if a.policy == "base" {
        ServerPolicy::Base
    } else {
        ServerPolicy::Learner(Arc::new(saved_policy(&a.policy, &sc)?))
    };
    Ok((sc, policy))
}

fn serve_connection(server: Server, conn: TcpStream) -> std::io::Result<()> {
    conn.set_nodelay(true)?;
    let reader = BufReader::new(conn.try_clone()?);
    serve_stream(server, reader, conn).map_err(std::io::Error::other)
}

/// Answers every line of `input` on `output`, flushing after each, until the input
/// ends or the output closes.
pub fn serve_stream(
    mut server: Server,
    mut input: impl BufRead,
    mut output: impl Write,
) -> anyhow::Result<()> {
    let mut buf = Vec::with_capacity(4096);
    loop {
        buf.clear();
        let (n, complete) = read_line_bounded(&mut input, &mut buf)?;
        if n == 0 {
            return Ok(());
        }
        let response = if !complete {
            format!(
                "{{\"id\":null,\"ok\":false,\"error\":{{\"field\":\"\",\"reason\":\"line longer than {MAX_LINE} bytes\"}}}}"
            )
        } else {
            match std::str::from_utf8(&buf) {
                Ok(line) if line.trim().is_empty() => continue,
                Ok(line) => server.handle_line(line.trim_end()),
                Err(_) => {
                    "{\"id\":null,\"ok\":false,\"error\":{\"field\":\"\",\"reason\":\"not UTF-8\"}}"
                        .to_string()
                }
            }
        };
        let written = output
            .write_all(response.as_bytes())
            .and_then(|_| output.write_all(b"\n"))
            .and_then(|_| output.flush());
        match written {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
            other => other?,
        }
    }
}

/// Reads one line into `buf`, keeping at most [`MAX_LINE`] bytes (the rest of a longer
/// line is read and dropped). Returns the bytes read (0 at the end) and whether the
/// line fitted.
fn read_line_bounded(
    input: &mut impl BufRead,
    buf: &mut Vec<u8>,
) -> std::io::Result<(usize, bool)> {
    let mut total = 0;
    let mut fits = true;
    loop {
        let chunk = input.fill_buf()?;
        if chunk.is_empty() {
            return Ok((total, fits));
        }
        let (used, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (i + 1, true),
            None => (chunk.len(), false),
        };
        if fits && buf.len() + used <= MAX_LINE {
            buf.extend_from_slice(&chunk[..used]);
        } else {
            fits = false;
        }
        total += used;
        input.consume(used);
        if done {
            return Ok((total, fits));
        }
    }
}
