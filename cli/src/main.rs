//! The `wholearm` command line: a thin layer over the library.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

/// Learn whole-arm grasping strategies in a batched planar simulator.
#[derive(Parser, Debug)]
#[command(name = "wholearm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a policy once from every test point and report success, failures and return.
    Eval(cli::EvalArgs),
    /// Train a SARSA(λ) policy, save it, and evaluate it greedily over the test points
    /// beside the base policy.
    Train(cli::TrainArgs),
    /// Train over a list of seeds: per-seed results and mean ± 95% CI beside the base policy.
    Sweep(cli::SweepArgs),
    /// Record one episode at every physics step and write it as a self-contained HTML
    /// player, an SVG filmstrip of its decisions or a GIF (by the --out extension).
    Replay(cli::ReplayArgs),
    /// Run a large batch of episodes headless and report throughput.
    Run(cli::RunArgs),
    /// Reproduce the thesis's simulation experiments (Chapter 4): CSV, SVG and REPORT.md.
    Experiment(cli::ExperimentArgs),
    /// Measure throughput: the full pipeline against a bare rapier2d loop.
    Bench(cli::BenchArgs),
    /// Check a scenario file and print what it describes.
    Check(cli::CheckArgs),
}

/// An error and its causes, `a: b: c`, each cause once: a cause whose text the message
/// already carries (an error that prints its source) is not repeated.
fn chain_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if text.contains(&c) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&c);
    }
    text
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(a) => cli::eval(a),
        Command::Train(a) => cli::train(a),
        Command::Sweep(a) => cli::sweep(a),
        Command::Replay(a) => cli::replay(a),
        Command::Run(a) => cli::run(a),
        Command::Experiment(a) => cli::experiment(a),
        Command::Bench(a) => cli::bench(a),
        Command::Check(a) => cli::check(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Not `eprintln!`: a closed stderr must not turn an error into a panic.
            let _ = writeln!(std::io::stderr(), "error: {}", chain_text(&e));
            ExitCode::FAILURE
        }
    }
}
