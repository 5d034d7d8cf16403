//! `wholearm check`: validate a scenario file and say what it describes.

use clap::Args;

use wholearm::scenario::limits::shorten;

use super::{load, outln, ScenarioArg};

/// `check` arguments.
#[derive(Args, Debug)]
pub struct CheckArgs {
    #[command(flatten)]
    pub scenario: ScenarioArg,
}

/// `wholearm check`.
pub fn check(a: CheckArgs) -> anyhow::Result<()> {
    let path = &a.scenario.path;
    let sc = load(path)?;
    outln!(
        "{}: ok — {} ({} links per arm, {} actions, state dimension {}, {} test points, reach {:.3} m)",
        path.display(),
        shorten(&sc.name, 64),
        sc.robot.links.len(),
        sc.action_count(),
        sc.state_dim(),
        sc.test_region.grid * sc.test_region.grid,
        sc.reach()
    )?;
    Ok(())
}
