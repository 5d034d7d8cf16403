//! Subcommand implementations, one file each, over the library; what they share is here:
//! scenario loading, checks of the command line's sizes and outputs, progress bars and
//! printing that survives a closed pipe.

mod args;
mod bench;
mod check;
mod eval;
mod experiment;
mod overrides;
mod replay;
mod run;
mod serve;
mod sweep;
mod train;
mod trials;

use std::fmt;
use std::io::{IsTerminal, Write};
use std::path::Path;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use wholearm::engine::PolicyKind;
use wholearm::scenario::limits::{MAX_ENVS, MAX_ENVS_PER_WORLD, MAX_SEEDS, MAX_THREADS};
use wholearm::scenario::{FieldError, Scenario};

pub use args::{NoiseArg, ScenarioArg, SeedArg, StreamSeedArg, ThreadsArg, TrainWorldsArg};
pub use bench::{bench, BenchArgs};
pub use check::{check, CheckArgs};
pub use eval::{eval, EvalArgs};
pub use experiment::{experiment, ExperimentArgs};
pub use overrides::Overrides;
pub use replay::{replay, ReplayArgs};
pub use run::{run, RunArgs};
pub use serve::{serve, ServeArgs};
pub use sweep::{sweep, SweepArgs};
pub use train::{train, TrainArgs};
pub use trials::{trials, TrialsArgs};

/// Writes to stdout. A closed stdout (`wholearm … | head`) is not an error: the command
/// carries on (its result files still get written) and prints nothing more.
pub fn emit(args: fmt::Arguments<'_>) -> std::io::Result<()> {
    match std::io::stdout().lock().write_fmt(args) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

/// `print!` through [`emit`]: returns `io::Result<()>` instead of panicking.
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::emit(format_args!($($t)*)) };
}

/// `println!` through [`emit`]: returns `io::Result<()>` instead of panicking.
macro_rules! outln {
    () => { $crate::cli::emit(format_args!("\n")) };
    ($($t:tt)*) => { $crate::cli::emit(format_args!("{}\n", format_args!($($t)*))) };
}

pub(crate) use {out, outln};

/// Parses a seed: a non-negative integer below 2^64.
pub fn parse_seed(text: &str) -> Result<u64, String> {
    text.trim().parse().map_err(|_| {
        format!(
            "seeds are non-negative integers (0 to {}), got `{text}`",
            u64::MAX
        )
    })
}

/// Reads and validates a scenario file.
fn load(path: &Path) -> anyhow::Result<Scenario> {
    Ok(Scenario::load(path)?)
}

/// `--rotation R`: the test points' object orientation, checked as the file's rotation
/// is (finite, every start clear of the robot); errors name the scenario `file`.
fn set_rotation(sc: &mut Scenario, r: f32, file: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        r.is_finite(),
        "--rotation {r}: must be a finite angle (rad)"
    );
    sc.test_region.rotation = r;
    sc.validate().map_err(|FieldError { field, reason }| {
        anyhow::anyhow!(
            "{}: --rotation {r}: field `{field}`: {reason}",
            file.display()
        )
    })
}

/// `--noise FILE|off`: the scenario (read from `file`) with that noise section.
fn apply_noise(sc: &Scenario, noise: &str, file: &Path) -> anyhow::Result<Scenario> {
    let path = (noise != "off").then(|| Path::new(noise));
    sc.with_noise(path, file)
        .map_err(|e| anyhow::anyhow!("--noise {noise}: {e}"))
}

/// Refuses thread counts beyond [`MAX_THREADS`].
fn check_threads(threads: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        threads <= MAX_THREADS,
        "--threads {threads}: at most {MAX_THREADS} (MAX_THREADS; 0 = all cores)"
    );
    Ok(())
}

/// Refuses environment counts outside 1..=[`MAX_ENVS`].
fn check_envs(envs: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=MAX_ENVS).contains(&envs),
        "--envs {envs}: 1 to {MAX_ENVS} (MAX_ENVS; about 26 KiB per env packed, 130 KiB alone)"
    );
    Ok(())
}

/// Refuses envs-per-world counts outside 1..=[`MAX_ENVS_PER_WORLD`].
fn check_envs_per_world(k: usize) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=MAX_ENVS_PER_WORLD).contains(&k),
        "--envs-per-world {k}: 1 to {MAX_ENVS_PER_WORLD} (MAX_ENVS_PER_WORLD)"
    );
    Ok(())
}

/// What a command prints (to stderr) when its K gives up exactness: `None` for K up to
/// [`wholearm::engine::EXACT_ENVS_PER_WORLD`].
fn exactness_note(k: usize) -> Option<String> {
    let exact = wholearm::engine::EXACT_ENVS_PER_WORLD;
    (k > exact).then(|| {
        format!(
            "note: K = {k} envs per world: results are not exact (an env's last bits depend on its cell and its world-mates); K <= {exact} runs every env bit for bit as alone"
        )
    })
}

/// Refuses seed counts outside 1..=[`MAX_SEEDS`].
fn check_seed_count(n: u64, flag: &str) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=MAX_SEEDS as u64).contains(&n),
        "{flag} {n}: 1 to {MAX_SEEDS} seeds (MAX_SEEDS)"
    );
    Ok(())
}

/// Makes sure `dir` is a folder results can be written to, before any work: creates it
/// if needed, refuses a file in its place, and tries a write.
fn prepare_out_dir(dir: &Path) -> anyhow::Result<()> {
    let d = dir.display();
    anyhow::ensure!(
        !dir.exists() || dir.is_dir(),
        "--out {d}: is a file, not a folder (results go into a folder)"
    );
    std::fs::create_dir_all(dir).with_context(|| format!("--out {d}: cannot create the folder"))?;
    let probe = dir.join(".wholearm-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {d}: cannot write into the folder"))?;
    std::fs::remove_file(&probe)
        .with_context(|| format!("--out {d}: cannot remove {}", probe.display()))?;
    Ok(())
}

/// Makes sure `file` can be written (`--json`), before any work: not a folder, its folder
/// exists, and a file can be created there. An existing file is left untouched.
fn check_out_file(file: &Path, flag: &str) -> anyhow::Result<()> {
    let f = file.display();
    anyhow::ensure!(!file.is_dir(), "{flag} {f}: is a folder, not a file");
    let parent = file
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    anyhow::ensure!(
        parent.is_dir(),
        "{flag} {f}: the folder {} does not exist",
        parent.display()
    );
    if file.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(file)
            .with_context(|| format!("{flag} {f}: cannot write the file"))?;
    } else {
        std::fs::File::create(file)
            .with_context(|| format!("{flag} {f}: cannot create the file"))?;
        std::fs::remove_file(file)
            .with_context(|| format!("{flag} {f}: cannot remove the test file"))?;
    }
    Ok(())
}

/// A fixed policy by name.
fn fixed_policy(name: &str) -> anyhow::Result<PolicyKind> {
    match name {
        "base" => Ok(PolicyKind::Base),
        "random" => Ok(PolicyKind::Random),
        other => anyhow::bail!("unknown policy `{other}` (expected `base` or `random`)"),
    }
}

/// Loads the saved policy file `name` (`--policy`) for `sc`: a missing file or a
/// folder is refused with what `--policy` expects.
fn saved_policy(name: &str, sc: &Scenario) -> anyhow::Result<wholearm::learner::Sarsa> {
    let path = Path::new(name);
    anyhow::ensure!(
        path.exists(),
        "--policy {name}: no such file (expected `base`, `random` or a saved policy file)"
    );
    anyhow::ensure!(
        path.is_file(),
        "--policy {name}: is a folder, not a policy file (train writes <folder>/policy.bin)"
    );
    wholearm::train::load_policy(path, sc)
}

/// A progress bar on a terminal, hidden otherwise.
fn progress(len: u64, unit: &str) -> anyhow::Result<ProgressBar> {
    if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(len);
        b.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {unit} eta {{eta}} {{msg}}"
            ))
            .context("progress template")?,
        );
        Ok(b)
    } else {
        Ok(ProgressBar::hidden())
    }
}

/// Progress over training passes: one step per run's pass, and the training env-steps
/// per second so far as the bar's message.
struct PassProgress {
    bar: ProgressBar,
    t0: std::time::Instant,
    env_steps: std::sync::atomic::AtomicU64,
}

impl PassProgress {
    /// A bar of `len` passes (runs × passes).
    fn new(len: u64) -> anyhow::Result<PassProgress> {
        Ok(PassProgress {
            bar: progress(len, "passes")?,
            t0: std::time::Instant::now(),
            env_steps: 0.into(),
        })
    }

    /// Counts one run's finished pass.
    fn pass(&self, report: &wholearm::train::PassReport) {
        use std::sync::atomic::Ordering::Relaxed;
        let total = self.env_steps.fetch_add(report.env_steps, Relaxed) + report.env_steps;
        let secs = self.t0.elapsed().as_secs_f64().max(1e-9);
        self.bar
            .set_message(format!("{:.0} k env-steps/s", total as f64 / secs / 1e3));
        self.bar.inc(1);
    }

    /// Removes the bar.
    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
