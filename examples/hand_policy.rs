//! Drives the batch API with a hand-written policy: close the arm at full speed until
//! the object is touched, then keep the shoulder still and wrap the elbow and wrist.
//!
//! Run: `cargo run --release --example hand_policy [SCENARIO]`

use wholearm::batch::BatchEnv;
use wholearm::scenario::Scenario;

/// Action index of per-joint digits (0: +Δ, 1: 0, 2: −Δ), shoulder most significant.
fn action(digits: [u16; 3]) -> u16 {
    digits[0] * 9 + digits[1] * 3 + digits[2]
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "scenarios/single_arm_small_box.ron".into());
    let sc = Scenario::load(&path)?;
    let n = 100;
    let mut env = BatchEnv::new(&sc, n, 7, 1)?;
    env.reset();
    let mut actions = vec![0u16; n];
    let (mut episodes, mut goals, mut ret) = (0u32, 0u32, vec![0.0f32; n]);
    let mut total_return = 0.0f64;
    while episodes < 300 {
        let step = env.step(&actions);
        for i in 0..n {
            ret[i] += step.rewards[i];
            if step.terminated[i] || step.truncated[i] {
                episodes += 1;
                goals +=
                    (step.infos[i].outcome == Some(wholearm::components::Outcome::Goal)) as u32;
                total_return += ret[i] as f64;
                ret[i] = 0.0;
            }
            actions[i] = if step.infos[i].contacts == 0 {
                action([0, 0, 0])
            } else {
                action([1, 0, 0])
            };
        }
    }
    println!(
        "{path}: {episodes} episodes, {goals} grasps ({:.1}%), mean undiscounted return {:.2}",
        100.0 * goals as f64 / episodes as f64,
        total_return / episodes as f64
    );
    Ok(())
}
