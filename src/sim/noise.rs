//! Draws of the scenario's `noise` section ([`crate::scenario::NoiseSpec`]): the start
//! pose and physical parameters of each episode, the perturbation of each action's
//! joint targets, and the noise on the state the policy sees.
//!
//! Every draw comes from the env's own stream ([`crate::sim::components::EnvRng`]), in a fixed
//! order: at an episode start the start pose (x, y, θ), then μ_table, μ_robot and the
//! mass, then the noise of the first state; at each decision the state's noise, at each
//! action the targets' perturbations (driven joints in order). Parts that are off draw
//! nothing, so a scenario without noise draws exactly what it drew before the section
//! existed. Nothing here allocates.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scenario::Scenario;
use crate::sim::components::{Arm, Link, StateVec};
use crate::sim::episode::EpisodePhysics;

/// Gaussian draws are truncated at this many σ (redrawn beyond): no start leaves the box
/// that validation checked.
pub const TRUNCATE_SIGMAS: f32 = 2.0;

/// A standard normal draw truncated at ±[`TRUNCATE_SIGMAS`].
fn truncated_normal(rng: &mut ChaCha8Rng) -> f32 {
    loop {
        let z: f32 = rng.sample(StandardNormal);
        if z.abs() <= TRUNCATE_SIGMAS {
            return z;
        }
    }
}

/// A uniform draw in `[lo, hi]` (no draw when the range is one value).
fn uniform(rng: &mut ChaCha8Rng, [lo, hi]: [f32; 2]) -> f32 {
    if lo < hi {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// The start pose and physics of an episode that the plan starts at `start`.
pub fn draw_episode(
    sc: &Scenario,
    rng: &mut ChaCha8Rng,
    start: [f32; 3],
) -> ([f32; 3], EpisodePhysics) {
    let n = &sc.noise;
    let mut pose = start;
    for (p, &sigma) in pose.iter_mut().zip(&n.start) {
        if sigma > 0.0 {
            *p += sigma * truncated_normal(rng);
        }
    }
    let mut physics = EpisodePhysics::nominal(sc);
    if let Some(r) = n.mu_table_scale {
        physics.mu_table *= uniform(rng, r);
    }
    if let Some(r) = n.mu_robot_scale {
        physics.mu_robot *= uniform(rng, r);
    }
    if let Some(r) = n.mass_scale {
        physics.mass *= uniform(rng, r);
    }
    (pose, physics)
}

/// Adds the actuator noise to the targets of the `links` that the active `arms` drive
/// (then clamped to their limits), as set for an action.
pub fn perturb_targets(sc: &Scenario, rng: &mut ChaCha8Rng, arms: &[Arm], links: &mut [Link]) {
    let sigma = sc.noise.actuator;
    if sigma <= 0.0 {
        return;
    }
    for link in Arm::active_links_mut(arms, links) {
        let z: f32 = rng.sample(StandardNormal);
        link.target = (link.target + sigma * z).clamp(link.limits[0], link.limits[1]);
    }
}

/// Adds the observation noise to the state `obs` the policy is about to see.
pub fn perturb_state(sc: &Scenario, rng: &mut ChaCha8Rng, obs: &mut StateVec) {
    let n = &sc.noise;
    if n.observation.is_empty() {
        return;
    }
    for (k, v) in obs.iter_mut().take(sc.state_dim()).enumerate() {
        let sigma = n.observation_sigma(k);
        if sigma > 0.0 {
            let z: f32 = rng.sample(StandardNormal);
            *v += sigma * z;
        }
    }
}
