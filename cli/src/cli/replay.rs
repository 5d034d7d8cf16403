//! `wholearm replay`: one episode recorded at every physics step, written as a
//! self-contained HTML player, an SVG filmstrip or a GIF.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::Args;

use wholearm::engine::PolicyKind;
use wholearm::eval::{write_atomic, BASE_POLICY};
use wholearm::replay::{record_episode, ReplayOptions, ReplayPolicy, ReplayStart};
use wholearm_cli::report::saved_policy_label;
use wholearm_render::Format;

use super::{
    check_out_file, fixed_policy, load, outln, saved_policy, set_rotation, ScenarioArg,
    StreamSeedArg,
};

/// `replay` arguments.
#[derive(Args, Debug)]
#[command(after_help = format!(
    "The file type follows the --out extension: .html (a self-contained player of every \
     physics step: play/pause, scrubber, speed, and per frame the action, joint angles, \
     object pose, contacts with friction cones, closure, reward and return), .svg (a \
     filmstrip of the decision points) or .gif (an animation). From a test point the \
     episode is the one `eval` runs from it with the same policy, rotation and seed.\n\n\
     The `base` policy: {BASE_POLICY}."
))]
pub struct ReplayArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
    /// Policy: `base`, `random`, or a saved policy file (`policy.bin` of `train`).
    #[arg(long, default_value = "base")]
    pub policy: String,
    /// Start at test point I (0-based, row by row from the region's near left corner;
    /// default 0).
    #[arg(long, conflicts_with = "at")]
    pub start: Option<usize>,
    /// Start the object at X,Y (m, torso frame) with orientation THETA (rad), e.g.
    /// `--at 0.05,0.45,0.3`; checked like the file's starts (within reach, clear of the
    /// robot).
    #[arg(long, value_name = "X,Y,THETA", allow_negative_numbers = true, value_parser = parse_pose)]
    pub at: Option<[f32; 3]>,
    /// Object rotation at the test points, rad (default: the scenario's); checked like
    /// eval's.
    #[arg(long, allow_negative_numbers = true, conflicts_with = "at")]
    pub rotation: Option<f32>,
    #[command(flatten)]
    pub streams: StreamSeedArg,
    /// Output file: .html, .svg or .gif.
    #[arg(long)]
    pub out: PathBuf,
}

/// Parses `X,Y,THETA`: three finite numbers.
fn parse_pose(text: &str) -> Result<[f32; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "expected X,Y,THETA (three numbers: m, m, rad), got `{text}`"
        ));
    }
    let mut out = [0.0f32; 3];
    for (v, (p, name)) in out.iter_mut().zip(parts.iter().zip(["X", "Y", "THETA"])) {
        *v = p
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{name} = `{p}` is not a finite number"))?;
    }
    Ok(out)
}

/// `wholearm replay`.
pub fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let format = Format::from_path(&a.out).ok_or_else(|| {
        anyhow::anyhow!(
            "--out {}: the file type comes from the extension: .html, .svg or .gif",
            a.out.display()
        )
    })?;
    let mut sc = load(&a.scenario.path)?;
    if let Some(r) = a.rotation {
        set_rotation(&mut sc, r, &a.scenario.path)?;
    }
    let points = sc.test_region.grid * sc.test_region.grid;
    let start = match (a.start, a.at) {
        (_, Some(p)) => {
            sc.check_start_pose(p)
                .map_err(|reason| anyhow::anyhow!("--at {},{},{}: {reason}", p[0], p[1], p[2]))?;
            ReplayStart::At(p)
        }
        (Some(i), None) => {
            anyhow::ensure!(
                i < points,
                "--start {i}: the test points are 0 to {}",
                points - 1
            );
            ReplayStart::Point(i)
        }
        (None, None) => ReplayStart::Point(0),
    };
    let (policy, label) = match fixed_policy(&a.policy) {
        Ok(PolicyKind::Random) => (ReplayPolicy::Random, None),
        Ok(_) => (ReplayPolicy::Base, None),
        Err(_) => (
            ReplayPolicy::Learner(Arc::new(saved_policy(&a.policy, &sc)?)),
            Some(format!(
                "learned ({})",
                saved_policy_label(Path::new(&a.policy))
            )),
        ),
    };
    check_out_file(&a.out, "--out")?;
    let mut replay = record_episode(
        &sc,
        &ReplayOptions {
            policy,
            start,
            rotation: None,
            seed: a.streams.seed,
        },
    )?;
    if let Some(label) = label {
        replay.policy = label;
    }
    let bytes = format.encode(&replay)?;
    write_atomic(&a.out, &bytes)?;
    let r = &replay.record;
    outln!(
        "{}: {} after {} actions ({} physics steps), return {:.3}",
        sc.name,
        r.outcome.as_str(),
        r.steps,
        replay.frames.len() - 1,
        r.ret
    )?;
    outln!("wrote {} ({} bytes)", a.out.display(), bytes.len())?;
    Ok(())
}
