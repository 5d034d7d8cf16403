//! The `wholearm` command line: a thin layer over the library.

use std::path::PathBuf;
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
    /// Train a SARSA(λ) policy, save it, and evaluate it greedily over the test points.
    Train(cli::TrainArgs),
    /// Train over a list of seeds: per-seed results and mean ± 95% CI beside the base policy.
    Sweep(cli::SweepArgs),
    /// Run a large batch of episodes headless and report throughput.
    Run(cli::RunArgs),
    /// Reproduce the thesis's simulation experiments (Chapter 4): CSV, SVG and REPORT.md.
    Experiment(cli::ExperimentArgs),
    /// Measure throughput: the full pipeline against a bare rapier2d loop.
    Bench(cli::BenchArgs),
    /// Check a scenario file and print what it describes.
    Check {
        /// Scenario file (.ron).
        scenario: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(a) => cli::eval(a),
        Command::Train(a) => cli::train(a),
        Command::Sweep(a) => cli::sweep(a),
        Command::Run(a) => cli::run(a),
        Command::Experiment(a) => cli::experiment(a),
        Command::Bench(a) => cli::bench(a),
        Command::Check { scenario } => cli::check(&scenario),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
