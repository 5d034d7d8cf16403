//! What follows a goal state: the squeeze, the post-grasp hold test, the lift verdict,
//! and the grasp quality ε.
//!
//! **In the episode.** When an episode reaches force closure and the engine judges
//! grasps (the scenario's `hold.enabled`; training episodes only when the reward depends
//! on the verdict, `rewards.dropped`), the env does not end at that decision. The reward
//! stage parks it in [`Phase::Squeeze`](crate::sim::components::Phase::Squeeze); the reset
//! stage starts the squeeze ([`begin_squeeze`]): every driven joint's target moves
//! `hold.squeeze × τ_max / Kp` ahead of its angle in the hugging direction, as a gripper
//! closes on contact, and the env is stepped for `hold.squeeze_time` with the table's
//! friction on. The judge_grasp stage then takes a snapshot of the squeezed grasp
//! ([`GraspCheck`]: link and object poses and velocities, joint impulses), reads the lift
//! verdict from it, and runs the hold test **in the env's own world**: each disturbance
//! of [`disturbance`] — a constant force of `force_scale × m·g` along each of
//! `directions` evenly spaced directions (from +x, counter-clockwise), then a torque of
//! `torque_scale × m·g·r` (r the radius of gyration) each way — acts on the object for
//! `duration`, every run starting from the snapshot, the motors holding the squeezed
//! targets, no table friction (unless `hold.table_friction`). The grasp holds when, at
//! every step of every run, the centre of mass is less than `max_displacement` from
//! where the squeeze left it and the object has turned less than `max_rotation`; the
//! first run that breaks either ends the test (the record keeps the worst displacement
//! and turn seen). The verdict comes back as
//! [`Phase::Judged`](crate::sim::components::Phase::Judged); the reward stage scores the goal
//! (`rewards.goal` if it held, `rewards.dropped` if not and that is set) and the episode
//! ends as a goal.
//!
//! Everything runs in the tick, on the engine's pool, allocation-free, from the env's
//! own state: no random draw, no other env read. Since the packed envs of a world run bit
//! for bit as alone, a verdict depends only on the episode, never on the threads, the
//! envs per world or the world-mates; and the episode's decisions, its return without
//! `rewards.dropped`, and its random stream are the same with the hold test on or off
//! (the env only spends more ticks before its next episode).
//!
//! **The lift verdict** ([`HoldResult::lift`]) is the PR2's test: the object lifted off
//! the table, only friction at the contacts carries its weight. From the contact normal
//! impulses of the squeeze's last step, `Σ μ·Nᵢ / (m·g)` (μ and m the episode's): the
//! grasp lifts when that is at least 1 and the squeeze moved the object less than
//! `max_displacement`.
//!
//! **Grasp quality** is the Ferrari–Canny ε of the goal decision's contacts
//! ([`crate::grasp::quality::ferrari_canny`], μ = `physics.mu_robot`, torques over the radius
//! of gyration): exactly the contacts the closure test saw. It is computed when the
//! records are taken ([`crate::sim::engine::Engine::drain_episodes`]) from the
//! [`GraspState`] the reset stage copies beside the record.

use bevy_ecs::prelude::Component;
use glam::Vec2;
use rapier2d::prelude::{Pose, RigidBodyHandle, Vector};

use crate::grasp::closure::{ContactPoint, MAX_CLOSURE_CONTACTS};
use crate::scenario::ObjectProps;
use crate::scenario::{HoldSpec, Scenario};
use crate::sim::components::{Arm, Contact, Link};
use crate::sim::shard::ShardPhysics;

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
    /// The state of `body` of `shard`, its env's cell at `offset`.
    pub fn read(shard: &ShardPhysics, body: RigidBodyHandle, offset: Vec2) -> BodyState {
        let rb = &shard.bodies[body];
        BodyState {
            position: rb.translation() - offset,
            angle: rb.rotation().angle(),
            linvel: rb.linvel(),
            angvel: rb.angvel(),
        }
    }

    /// Puts `body` of `shard` (its env's cell at `offset`) in this state.
    pub fn write(&self, shard: &mut ShardPhysics, body: RigidBodyHandle, offset: Vec2) {
        let rb = &mut shard.bodies[body];
        rb.set_position(Pose::new(self.position + offset, self.angle), true);
        rb.set_linvel(self.linvel, true);
        rb.set_angvel(self.angvel, true);
    }
}

/// One link of a squeezed grasp: its body and its joint's impulses.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkState {
    /// The link's body.
    pub body: BodyState,
    /// The joint's accumulated impulses (rapier's warm start).
    pub impulses: glam::Vec3,
}

/// The goal decision's contacts, copied beside the episode's record by the reset stage
/// (a fixed size: no allocation) for the grasp quality ε.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspState {
    /// Index of the episode's record in its shard's log.
    pub record: u32,
    /// The object's centre of mass at the goal decision, torso frame, m.
    pub com: Vec2,
    /// The contacts of the goal decision (`contact_count` of them), torso frame.
    pub contacts: [ContactPoint; MAX_CLOSURE_CONTACTS],
    /// Number of contacts.
    pub contact_count: u16,
}

impl GraspState {
    /// The goal decision's grasp: the active slots of the contact `pool`, the centre of
    /// mass `com`, for the record at index `record`.
    pub fn capture(pool: &[Contact], com: Vec2, record: u32) -> GraspState {
        let mut g = GraspState {
            record,
            com,
            contacts: [ContactPoint::default(); MAX_CLOSURE_CONTACTS],
            contact_count: 0,
        };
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
        crate::grasp::quality::ferrari_canny(
            self.contacts(),
            self.com,
            sc.physics.mu_robot,
            object.gyration_radius,
        )
        .unwrap_or(0.0)
    }
}

/// The result of a goal's squeeze and hold test.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HoldResult {
    /// The object stayed within both thresholds under every disturbance.
    pub holds: bool,
    /// Largest distance of the centre of mass from the squeezed grasp's, over every step
    /// of the runs made (the test stops at the first run that breaks a threshold), m
    /// (infinite if the simulation broke down).
    pub displacement: f32,
    /// Largest turn of the object from the squeezed grasp's orientation, rad (infinite
    /// if the simulation broke down).
    pub rotation: f32,
    /// The lift verdict: `lift ≥ 1` and the squeeze moved the object less than
    /// `max_displacement`.
    #[serde(default)]
    pub lifts: bool,
    /// `Σ μ·Nᵢ / (m·g)` at the end of the squeeze: the share of the object's weight the
    /// contacts' friction carries when it is lifted off the table.
    #[serde(default)]
    pub lift: f32,
    /// How far the squeeze moved the centre of mass from the goal decision's, m.
    #[serde(default)]
    pub squeeze_shift: f32,
    /// The disturbance run that broke a threshold (1-based, in [`disturbance`] order:
    /// the directions, then the torque +, −); 0 when the grasp held.
    #[serde(default)]
    pub failed_run: u8,
}

/// One disturbance: a constant force (N) and torque (N·m) on the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Force on the centre of mass, N, torso frame.
    pub force: Vec2,
    /// Torque, N·m, counter-clockwise positive.
    pub torque: f32,
}

/// Number of disturbance runs of `spec`: its directions, then the two torques.
pub fn run_count(spec: &HoldSpec) -> u32 {
    spec.directions.max(1) + 2
}

/// Disturbance `k` (0-based, below [`run_count`]) of `spec` for an object of mass `mass`
/// (kg) and radius of gyration `gyration` (m) under `gravity` (m/s²): for `k <
/// directions` a force of `force_scale · m · g` at angle `2πk / directions` from +x,
/// then the torques `+` and `− torque_scale · m · g · r`.
pub fn disturbance(spec: &HoldSpec, k: u32, mass: f32, gyration: f32, gravity: f32) -> Disturbance {
    let weight = mass * gravity;
    let n = spec.directions.max(1);
    if k < n {
        let a = std::f64::consts::TAU * f64::from(k) / f64::from(n);
        Disturbance {
            force: spec.force_scale * weight * Vec2::new(a.cos() as f32, a.sin() as f32),
            torque: 0.0,
        }
    } else {
        let sign = if k == n { 1.0 } else { -1.0 };
        Disturbance {
            force: Vec2::ZERO,
            torque: sign * spec.torque_scale * weight * gyration,
        }
    }
}

/// Every disturbance of `spec` for `object` (mass and radius of gyration) under `gravity`,
/// in run order.
pub fn disturbances(spec: &HoldSpec, object: &ObjectProps, gravity: f32) -> Vec<Disturbance> {
    (0..run_count(spec))
        .map(|k| disturbance(spec, k, object.mass, object.gyration_radius, gravity))
        .collect()
}

/// The target lead of the squeeze for a joint of stiffness `kp` and torque limit
/// `torque_max` (rad): `squeeze · τ_max / Kp`.
pub fn squeeze_lead(spec: &HoldSpec, kp: f32, torque_max: f32) -> f32 {
    spec.squeeze * torque_max / kp.max(1e-6)
}

/// The per-env state of a goal's judgement: the goal decision's pose, the squeezed
/// grasp every disturbance run starts from, and the worst motion seen so far. Written
/// by the reset and judge_grasp stages; fixed-size.
#[derive(Component, Debug, Clone, Default)]
pub struct GraspCheck {
    /// The object's pose at the goal decision (x, y, θ, torso frame): the record's final
    /// pose.
    pub goal_pose: [f32; 3],
    /// The object's centre of mass at the goal decision, torso frame.
    pub goal_com: Vec2,
    /// The links of the squeezed grasp, right arm first.
    pub links: [LinkState; MAX_ENV_LINKS],
    /// The object of the squeezed grasp.
    pub object: BodyState,
    /// Its centre of mass, torso frame.
    pub com: Vec2,
    /// The verdict so far (complete once the env is `Judged`).
    pub result: Option<HoldResult>,
}

/// Starts the squeeze of one env: remembers the goal decision's object pose and centre of
/// mass in `check`, and moves the target of every joint of `links` that an active arm of
/// `arms` drives to at least its
/// angle plus [`squeeze_lead`] (hugging positive, within its limits; a target already
/// further ahead, the last action's, stays), marked for the motors.
pub fn begin_squeeze(
    sc: &Scenario,
    check: &mut GraspCheck,
    arms: &[Arm],
    links: &mut [Link],
    pose: [f32; 3],
    com: Vec2,
) {
    check.goal_pose = pose;
    check.goal_com = com;
    check.result = None;
    let spec = &sc.hold;
    for link in Arm::active_links_mut(arms, links) {
        let torque_max = sc.robot.links[link.index as usize].torque_max;
        let lead = squeeze_lead(spec, link.kp, torque_max);
        let target = link.target.max(link.angle + lead);
        link.target = target.clamp(link.limits[0], link.limits[1]);
        link.target_dirty = true;
    }
}

/// Copies the squeezed grasp of the env whose cell is at `offset` in `shard` (links
/// `links`, object body `object`) into `check`.
pub fn snapshot(
    shard: &ShardPhysics,
    offset: Vec2,
    links: &[Link],
    object: RigidBodyHandle,
    check: &mut GraspCheck,
) {
    for (state, link) in check.links.iter_mut().zip(links) {
        *state = LinkState {
            body: BodyState::read(shard, link.body, offset),
            impulses: shard
                .joints
                .get(link.joint)
                .map_or(glam::Vec3::ZERO, |j| j.impulses),
        };
    }
    check.object = BodyState::read(shard, object, offset);
    check.com = shard.bodies[object].center_of_mass() - offset;
}

/// Puts env `slot`'s bodies back at the squeezed grasp of `check` (velocities and joint
/// impulses too) and sets the object's applied force and torque to `d`.
pub fn begin_run(
    shard: &mut ShardPhysics,
    offset: Vec2,
    links: &[Link],
    object: RigidBodyHandle,
    check: &GraspCheck,
    d: Disturbance,
) {
    for (state, link) in check.links.iter().zip(links) {
        state.body.write(shard, link.body, offset);
        if let Some(j) = shard.joints.get_mut(link.joint, true) {
            j.impulses = state.impulses;
        }
    }
    check.object.write(shard, object, offset);
    let rb = &mut shard.bodies[object];
    rb.reset_forces(true);
    rb.reset_torques(true);
    rb.add_force(Vector::new(d.force.x, d.force.y), true);
    rb.add_torque(d.torque, true);
}

impl Disturbance {
    /// No load.
    pub const NONE: Disturbance = Disturbance {
        force: Vec2::ZERO,
        torque: 0.0,
    };
}

/// Takes the disturbance off the object (the end of the test).
pub fn end_runs(shard: &mut ShardPhysics, object: RigidBodyHandle) {
    let rb = &mut shard.bodies[object];
    rb.reset_forces(true);
    rb.reset_torques(true);
}

/// `a` wrapped into [−π, π).
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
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
        assert_eq!(run_count(&spec), 10);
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

    #[test]
    fn the_squeeze_presses_with_a_share_of_the_torque_limit() {
        let spec = HoldSpec {
            squeeze: 0.25,
            ..HoldSpec::default()
        };
        // Kp · lead = squeeze · τ_max.
        let lead = squeeze_lead(&spec, 40.0, 30.0);
        assert!((40.0 * lead - 0.25 * 30.0).abs() < 1e-5);
        assert_eq!(squeeze_lead(&HoldSpec::default(), 4.0, 10.0), 0.0);
    }
}
