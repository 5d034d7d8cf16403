//! Goal-state checks: the grasp quality ε of a goal state and the post-grasp hold test.
//!
//! When an episode ends in a goal state and episodes are recorded, the reset stage
//! copies the env's grasp — the bodies' poses and velocities, the motor targets and
//! joint impulses, the object's contacts — into a [`GraspState`] beside the record
//! (allocation-free: the log's buffers are reserved up front). The checks run when the
//! records are taken ([`crate::engine::Engine::drain_episodes`]), one grasp per task on
//! the engine's pool, and never touch the running worlds: the env's trajectory, and
//! every other field of its record, are the same with the checks on or off.
//!
//! **Grasp quality** is the Ferrari–Canny ε of the goal state's contacts
//! ([`crate::quality::ferrari_canny`], μ = `physics.mu_robot`, torques over the radius
//! of gyration): exactly the contacts the closure test saw.
//!
//! **The hold test** ([`hold_test`], scenario section `hold`) is the simulator's analogue
//! of lifting the object. Each disturbance runs in a scratch rapier world of one env
//! built by [`ShardPhysics::build`] and set to the grasp state: links and object at their
//! poses and velocities, the motors holding the grasp's targets, the joints' impulses
//! carried over. A constant force of `force_scale × m·g` acts on the object's centre of
//! mass along each of `directions` evenly spaced directions (from +x, counter-clockwise)
//! in turn, then a torque of `torque_scale × m·g·r` (r the radius of gyration) each way,
//! each for `duration`, stepped with the pipeline's own step (and, with
//! `hold.table_friction`, its table friction). Every run starts from a fresh world, so
//! none depends on another. The grasp holds when, at every step of every run, the centre
//! of mass is less than `max_displacement` from where it was and the object has turned
//! less than `max_rotation`; the record keeps the worst displacement and turn seen.
//!
//! The result depends only on the grasp state and the scenario, never on the threads,
//! the envs per world or the other envs of the shard.

use glam::Vec2;
use rapier2d::prelude::{Pose, RigidBodyHandle, Vector};

use crate::closure::{ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::components::{Contact, Link, Object};
use crate::scenario::{hold_steps, HoldSpec, Scenario};
use crate::shard::{ObjectProps, ShardPhysics};
use crate::step::{StepParams, TableFriction};

/// Most links of one env (two arms of at most four).
pub const MAX_ENV_LINKS: usize = 2 * crate::scenario::MAX_LINKS;

/// The pose and velocity of one body, in its env's torso frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BodyState {
    /// Translation of the body origin, m.
    pub position: Vec2,
    /// Rotation, rad.
    pub angle: f32,
    /// Linear velocity, m/s.
    pub linvel: Vec2,
    /// Angular velocity, rad/s.
    pub angvel: f32,
}

impl BodyState {
    fn read(shard: &ShardPhysics, body: RigidBodyHandle, offset: Vec2) -> BodyState {
        let rb = &shard.bodies[body];
        BodyState {
            position: rb.translation() - offset,
            angle: rb.rotation().angle(),
            linvel: rb.linvel(),
            angvel: rb.angvel(),
        }
    }

    fn write(&self, shard: &mut ShardPhysics, body: RigidBodyHandle) {
        let rb = &mut shard.bodies[body];
        rb.set_position(Pose::new(self.position, self.angle), true);
        rb.set_linvel(self.linvel, true);
        rb.set_angvel(self.angvel, true);
    }
}

/// One link of a grasp: its body, its motor's target and its joint's impulses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkState {
    /// The link's body.
    pub body: BodyState,
    /// Motor target, rad (hugging positive).
    pub target: f32,
    /// The joint's accumulated impulses (rapier's warm start).
    pub impulses: glam::Vec3,
}

/// Everything the goal-state checks need of one env at its goal decision, copied out
/// of its shard in the reset stage (a fixed size: no allocation).
#[derive(Debug, Clone, PartialEq)]
pub struct GraspState {
    /// Index of the episode's record in its shard's log.
    pub record: u32,
    /// The links, right arm first (`link_count` of them).
    pub links: [LinkState; MAX_ENV_LINKS],
    /// Number of links.
    pub link_count: u8,
    /// The object's body.
    pub object: BodyState,
    /// The object's centre of mass, torso frame, m.
    pub com: Vec2,
    /// The contacts of the goal decision (`contact_count` of them), torso frame.
    pub contacts: [ContactPoint; MAX_CLOSURE_CONTACTS],
    /// Number of contacts.
    pub contact_count: u16,
    /// The episode's physics (friction, mass): the hold test runs with them.
    pub physics: crate::noise::EpisodePhysics,
}

impl GraspState {
    /// Copies the grasp of env `slot` of `shard` (cell origin `offset`): its `links`, its
    /// `object`, its contact `pool` (active slots), for the record at index `record`.
    pub fn capture(
        shard: &ShardPhysics,
        slot: usize,
        offset: Vec2,
        links: &[Link],
        object: &Object,
        pool: &[Contact],
        record: u32,
    ) -> GraspState {
        let mut g = GraspState {
            record,
            links: [LinkState::default(); MAX_ENV_LINKS],
            link_count: links.len().min(MAX_ENV_LINKS) as u8,
            object: BodyState::read(shard, shard.envs[slot].object, offset),
            com: object.com,
            contacts: [ContactPoint::default(); MAX_CLOSURE_CONTACTS],
            contact_count: 0,
            physics: object.physics,
        };
        for (state, link) in g.links.iter_mut().zip(links) {
            *state = LinkState {
                body: BodyState::read(shard, link.body, offset),
                target: link.target,
                impulses: shard
                    .joints
                    .get(link.joint)
                    .map_or(glam::Vec3::ZERO, |j| j.impulses),
            };
        }
        let mut n = 0;
        for c in pool.iter().filter(|c| c.active).take(MAX_CLOSURE_CONTACTS) {
            g.contacts[n] = c.point;
            n += 1;
        }
        g.contact_count = n as u16;
        g
    }

    /// The goal decision's contacts.
    pub fn contacts(&self) -> &[ContactPoint] {
        &self.contacts[..self.contact_count as usize]
    }

    /// The Ferrari–Canny ε of the grasp's contacts (μ = `physics.mu_robot`, torques over
    /// the radius of gyration of `object`); 0 for contacts the metric refuses.
    pub fn epsilon(&self, sc: &Scenario, object: &ObjectProps) -> f32 {
        crate::quality::ferrari_canny(
            self.contacts(),
            self.com,
            sc.physics.mu_robot,
            object.gyration_radius,
        )
        .unwrap_or(0.0)
    }
}

/// The result of a hold test.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HoldResult {
    /// The object stayed within both thresholds under every disturbance.
    pub holds: bool,
    /// Largest distance of the centre of mass from the grasp state's, over every step
    /// of every disturbance, m (infinite if the simulation broke down).
    pub displacement: f32,
    /// Largest turn of the object from the grasp state's orientation, rad (infinite if
    /// the simulation broke down).
    pub rotation: f32,
}

/// One disturbance: a constant force (N) and torque (N·m) on the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Force on the centre of mass, N, torso frame.
    pub force: Vec2,
    /// Torque, N·m, counter-clockwise positive.
    pub torque: f32,
}

/// The disturbances of `spec` for an object of mass `object.mass` (`gravity` in m/s²):
/// `directions` forces of `force_scale · m · g` at angles `2πk / directions` from +x,
/// then the torques `± torque_scale · m · g · r`.
pub fn disturbances(spec: &HoldSpec, object: &ObjectProps, gravity: f32) -> Vec<Disturbance> {
    let weight = object.mass * gravity;
    let f = spec.force_scale * weight;
    let t = spec.torque_scale * weight * object.gyration_radius;
    let n = spec.directions.max(1);
    let mut out: Vec<Disturbance> = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / f64::from(n);
            Disturbance {
                force: f * Vec2::new(a.cos() as f32, a.sin() as f32),
                torque: 0.0,
            }
        })
        .collect();
    for sign in [1.0, -1.0] {
        out.push(Disturbance {
            force: Vec2::ZERO,
            torque: sign * t,
        });
    }
    out
}

/// A world of one env (slot 0, at the origin) set to `grasp`.
pub fn scratch_world(sc: &Scenario, grasp: &GraspState) -> ShardPhysics {
    let start = [
        grasp.object.position.x,
        grasp.object.position.y,
        grasp.object.angle,
    ];
    let mut w = ShardPhysics::build(sc, 1, &[start], crate::shard::Layout::Stacked);
    let h = w.envs[0].clone();
    let n = sc.robot.links.len();
    for (k, (state, &(body, _, joint))) in grasp.links.iter().zip(&h.links).enumerate() {
        state.body.write(&mut w, body);
        let sign = if k < n { 1.0 } else { -1.0 };
        let spec = &sc.robot.links[k % n];
        if let Some(j) = w.joints.get_mut(joint, true) {
            j.impulses = state.impulses;
            if let Some(rev) = j.data.as_revolute_mut() {
                rev.set_motor_position(sign * state.target, spec.kp, spec.kd);
            }
        }
    }
    grasp.object.write(&mut w, h.object);
    if sc.noise.draws_physics() {
        w.apply_episode_physics(sc, 0, &grasp.physics);
    }
    w
}

/// The worst displacement and turn of one disturbance run from `grasp`.
fn run_disturbance(
    sc: &Scenario,
    table: Option<TableFriction>,
    grasp: &GraspState,
    d: Disturbance,
    steps: u64,
) -> (f32, f32) {
    let mut w = scratch_world(sc, grasp);
    let object = w.envs[0].object;
    {
        let rb = &mut w.bodies[object];
        rb.add_force(Vector::new(d.force.x, d.force.y), true);
        rb.add_torque(d.torque, true);
    }
    let (mut worst_d, mut worst_r) = (0.0f32, 0.0f32);
    for _ in 0..steps {
        if let Some(t) = &table {
            t.apply(&mut w.bodies, object);
        }
        w.step();
        let rb = &w.bodies[object];
        let dist = (rb.center_of_mass() - grasp.com).length();
        let turn = wrap_angle(rb.rotation().angle() - grasp.object.angle).abs();
        if !(dist.is_finite() && turn.is_finite()) {
            return (f32::INFINITY, f32::INFINITY);
        }
        worst_d = worst_d.max(dist);
        worst_r = worst_r.max(turn);
    }
    (worst_d, worst_r)
}

/// `a` wrapped into [−π, π).
fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

/// The hold test of `grasp` (see the [module docs](self)): every disturbance of
/// `sc.hold` from the grasp state, each in a fresh scratch world stepped `duration / dt`
/// times. Allocates (the scratch worlds); runs outside the tick.
pub fn hold_test(
    sc: &Scenario,
    step: &StepParams,
    object: &ObjectProps,
    grasp: &GraspState,
) -> HoldResult {
    let (mut worst_d, mut worst_r) = (0.0f32, 0.0f32);
    for run in hold_runs(sc, step, object, grasp) {
        worst_d = worst_d.max(run.displacement);
        worst_r = worst_r.max(run.rotation);
    }
    HoldResult {
        holds: worst_d < sc.hold.max_displacement && worst_r < sc.hold.max_rotation,
        displacement: worst_d,
        rotation: worst_r,
    }
}

/// One disturbance of a hold test and how far it moved the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldRun {
    /// The disturbance.
    pub disturbance: Disturbance,
    /// Largest displacement of the centre of mass during the run, m.
    pub displacement: f32,
    /// Largest turn during the run, rad.
    pub rotation: f32,
}

/// Every run of the hold test of `grasp`, in [`disturbances`] order ([`hold_test`] is
/// their worst).
pub fn hold_runs(
    sc: &Scenario,
    step: &StepParams,
    object: &ObjectProps,
    grasp: &GraspState,
) -> Vec<HoldRun> {
    let spec = &sc.hold;
    let steps = hold_steps(spec.duration, step.dt);
    // The load of the episode's object (its mass may be the noise section's draw).
    let episode = ObjectProps {
        mass: grasp.physics.mass,
        ..*object
    };
    // The episode's table friction, when the test keeps it.
    let table = spec
        .table_friction
        .then(|| TableFriction::new(grasp.physics.mu_table, &sc.physics, object));
    disturbances(spec, &episode, sc.physics.gravity)
        .into_iter()
        .map(|d| {
            let (displacement, rotation) = run_disturbance(sc, table, grasp, d, steps);
            HoldRun {
                disturbance: d,
                displacement,
                rotation,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_wrap_into_a_half_turn_either_way() {
        use std::f32::consts::PI;
        assert!((wrap_angle(0.1) - 0.1).abs() < 1e-6);
        assert!((wrap_angle(2.0 * PI - 0.1) + 0.1).abs() < 1e-5);
        assert!((wrap_angle(-2.0 * PI + 0.1) - 0.1).abs() < 1e-5);
        assert!(wrap_angle(3.0 * PI).abs() <= PI + 1e-5);
    }

    #[test]
    fn disturbances_are_the_weight_in_every_direction_and_the_torque_both_ways() {
        let object = ObjectProps {
            mass: 0.5,
            inertia: 0.5 * 0.01,
            gyration_radius: 0.1,
            friction_radius: 0.05,
        };
        let spec = HoldSpec::default();
        let d = disturbances(&spec, &object, 9.81);
        assert_eq!(d.len(), 10);
        let w = 0.5 * 9.81;
        let mut sum = Vec2::ZERO;
        for (k, x) in d[..8].iter().enumerate() {
            assert!((x.force.length() - w).abs() < 1e-5, "{k}: {x:?}");
            assert_eq!(x.torque, 0.0);
            sum += x.force;
        }
        assert!(sum.length() < 1e-5, "the directions cancel: {sum}");
        assert!((d[0].force - Vec2::new(w, 0.0)).length() < 1e-6);
        assert!((d[2].force - Vec2::new(0.0, w)).length() < 1e-5);
        assert_eq!(d[8].force, Vec2::ZERO);
        assert!((d[8].torque - w * 0.1).abs() < 1e-6);
        assert_eq!(d[9].torque, -d[8].torque);
    }
}
