//! Stage 9: the force-closure test on each deciding env's contacts.

use bevy_ecs::prelude::*;

use super::tables::{table_mut, table_ref};
use crate::grasp::closure::{is_force_closure, ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::sim::components::{Contact, EnvState, Object, Phase};
use crate::sim::resources::SimConfig;

/// Sets `closure` on every deciding env: the friction-cone wrenches of its contacts
/// (μ = the robot's friction, torques about the object's centre of mass scaled by its
/// radius of gyration) positively span the wrench space.
pub fn check_force_closure(
    cfg: Res<SimConfig>,
    mut envs: Query<&mut EnvState>,
    objects: Query<&Object>,
    contacts: Query<&Contact>,
) {
    table_mut!(envs, envs);
    table_ref!(objects, objects);
    table_ref!(contacts, contacts);
    let mu = cfg.scenario.physics.mu_robot;
    let scale = cfg.object.gyration_radius;
    for ((env, obj), pool) in envs
        .iter_mut()
        .zip(objects.iter())
        .zip(contacts.chunks(cfg.contact_slots))
    {
        if !matches!(env.phase, Phase::Deciding { .. }) {
            continue;
        }
        let mut pts = [ContactPoint::default(); MAX_CLOSURE_CONTACTS];
        let mut n = 0;
        for c in pool.iter().filter(|c| c.active).take(MAX_CLOSURE_CONTACTS) {
            pts[n] = c.point;
            n += 1;
        }
        env.closure = is_force_closure(&pts[..n], obj.com, mu, scale);
    }
}
