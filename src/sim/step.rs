//! Step parameters: every number that defines one physics step, one action and its end,
//! derived once from the scenario (as rapier's `IntegrationParameters` are), and the
//! per-step rules that read them.
//!
//! [`StepParams`] is a resource of every shard world; the tick's systems read it and
//! nothing re-derives these numbers from the [`Scenario`]. The rules below — decoding an
//! action into joint targets, sending changed targets to the motors, the table friction,
//! the end of an action — are the ones the systems run, as plain functions, so that the
//! benchmark's bare rapier loop (`wholearm-cli`'s `bench`) calls the very same code and
//! the two cannot drift apart.

use bevy_ecs::prelude::Resource;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier2d::prelude::{
    ImpulseJointSet, IntegrationParameters, RigidBodyHandle, RigidBodySet, Vector,
};

use crate::scenario::ObjectProps;
use crate::scenario::{PhysicsSpec, Scenario};
use crate::sim::components::{Arm, Link};
use crate::sim::episode::TableFriction;

/// The numbers of one physics step, one action and its end, from the scenario. Built
/// once ([`StepParams::new`]) and inserted into every shard world.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Physics time step, s (`physics.dt`; default 1/60).
    pub dt: f32,
    /// Solver iterations per physics step (`physics.solver_iterations`; default 4).
    pub solver_iterations: usize,
    /// Joint increment Δ of one action digit, rad (`control.delta`; default 0.1).
    pub delta: f32,
    /// An action ends when every active joint is within this of its target, rad
    /// (`control.joint_tolerance`; default 0.033).
    pub joint_tolerance: f32,
    /// An action ends after at most this many physics steps (`control.step_cap`;
    /// default 60).
    pub step_cap: u32,
    /// An episode times out after this many actions (`control.action_cap`; default 35).
    pub action_cap: u32,
    /// Two shapes touch when their distance is at most this, m
    /// (`physics.contact_tolerance`; default 0.005).
    pub contact_tolerance: f32,
    /// The table's friction on the object, per physics step.
    pub table: TableFriction,
    /// Number of actions, 3^`driven_joints`.
    pub actions: usize,
    /// Joints the policy drives independently: one base-3 digit of the action each
    /// ([`Scenario::driven_joints`]; 3 for both reference problems).
    pub driven_joints: usize,
    /// Links per arm.
    pub links_per_arm: usize,
}

/// Rapier's integration parameters of a shard's world of `envs` envs: `physics.dt` and
/// `physics.solver_iterations`, contact recycling off (the closure test needs fresh
/// contact normals at every step), rapier's constraint colours all on its parallel path
/// ([`PARALLEL_COLOUR_THRESHOLD`]) in a world of several envs and all on its serial path
/// in a world of one (where SIMD lanes would mostly be padding), rapier's defaults
/// otherwise. Both colour settings give a world of one env the same trajectory, bit for
/// bit.
pub fn integration_parameters(physics: &PhysicsSpec, envs: usize) -> IntegrationParameters {
    let colours = if envs > 1 {
        PARALLEL_COLOUR_THRESHOLD
    } else {
        usize::MAX
    };
    IntegrationParameters {
        dt: physics.dt,
        num_solver_iterations: physics.solver_iterations,
        contact_recycling: false,
        min_parallel_color_joints: colours,
        min_parallel_color_contact_chunks: colours,
        ..IntegrationParameters::default()
    }
}

/// The smallest constraint colour (joints, or chunks of contact manifolds, over a whole
/// world) that rapier solves on its parallel SIMD path in a world of several envs;
/// smaller colours wait for a serial tail. Stock rapier uses 64 joints / 32 chunks, so
/// whether an env's colour is parallel depends on how many world-mates share it, and
/// packed envs couple. At 1 every colour is parallel: an env's Gauss–Seidel order is its
/// own, packed envs (up to [`crate::sim::engine::EXACT_ENVS_PER_WORLD`]) follow their one-env
/// trajectories bit for bit, and the solver is faster (ARCHITECTURE.md, "Packed worlds
/// that stay exact").
pub const PARALLEL_COLOUR_THRESHOLD: usize = 1;

impl StepParams {
    /// The step parameters of `sc`, whose object has the properties `object`
    /// ([`crate::scenario::object_props`]).
    pub fn new(sc: &Scenario, object: &ObjectProps) -> StepParams {
        let (p, c) = (&sc.physics, &sc.control);
        let ip = integration_parameters(p, 1);
        StepParams {
            dt: ip.dt,
            solver_iterations: ip.num_solver_iterations,
            delta: c.delta,
            joint_tolerance: c.joint_tolerance,
            step_cap: c.step_cap,
            action_cap: c.action_cap,
            contact_tolerance: p.contact_tolerance,
            table: TableFriction::new(p.mu_table, p, object),
            actions: sc.action_count(),
            driven_joints: sc.driven_joints(),
            links_per_arm: sc.robot.links.len(),
        }
    }

    /// Links per env (both arms).
    pub fn links_per_env(&self) -> usize {
        2 * self.links_per_arm
    }

    /// The joint increment `action` gives link `k` of an env (right arm's links first):
    /// +Δ, 0 or −Δ for the base-3 digit 0, 1 or 2 of the link's joint among the driven
    /// joints, the first joint of the first driven arm most significant; a mirrored
    /// left arm reads the right arm's digits.
    pub fn joint_delta(&self, action: usize, k: usize) -> f32 {
        let n = self.links_per_arm;
        self.digit_delta(action, if self.driven_joints > n { k } else { k % n })
    }

    /// The joint increment of base-3 digit `digit` of `action` (0 the most significant):
    /// +Δ, 0 or −Δ for the digit 0, 1 or 2 ([`crate::sim::components::Arm::first_digit`]).
    pub fn digit_delta(&self, action: usize, digit: usize) -> f32 {
        let place = 3usize.pow((self.driven_joints - 1 - digit) as u32);
        match (action / place) % 3 {
            0 => self.delta,
            1 => 0.0,
            _ => -self.delta,
        }
    }

    /// A uniformly random action from `rng` (the random policy's draw).
    pub fn random_action(&self, rng: &mut ChaCha8Rng) -> usize {
        rng.random_range(0..self.actions)
    }

    /// Sets the targets of the links of one env's active `arms` for `action`: each joint's
    /// measured angle plus its digit's increment ([`Self::digit_delta`]), clamped to its
    /// limits, marked for [`drive_motors`]: link k of the env moves by
    /// [`Self::joint_delta`]`(action, k)` if its arm is active.
    pub fn set_arm_targets(&self, arms: &[Arm], links: &mut [Link], action: usize) {
        for arm in arms.iter().filter(|a| a.active) {
            for (j, link) in links[arm.link_range()].iter_mut().enumerate() {
                let d = self.digit_delta(action, usize::from(arm.first_digit) + j);
                link.target = (link.angle + d).clamp(link.limits[0], link.limits[1]);
                link.target_dirty = true;
            }
        }
    }

    /// True when every joint of one env's `links` that its active `arms` drive is within
    /// the joint tolerance of its target (the action has settled).
    pub fn settled(&self, arms: &[Arm], links: &[Link]) -> bool {
        Arm::active_links(arms, links).all(|l| (l.angle - l.target).abs() <= self.joint_tolerance)
    }
}

/// Sends every changed target of `links` to its joint's force-based motor,
/// τ = Kp (q* − q) − Kd q̇ saturated at τ_max, solved implicitly by rapier. Only changed
/// joints are touched: each edit makes rapier re-assemble the world's joint constraints.
pub fn drive_motors(joints: &mut ImpulseJointSet, links: &mut [Link]) {
    for link in links.iter_mut().filter(|l| l.target_dirty) {
        link.target_dirty = false;
        if let Some(j) = joints.get_mut(link.joint, true) {
            if let Some(rev) = j.data.as_revolute_mut() {
                rev.set_motor_position(link.side.sign() * link.target, link.kp, link.kd);
            }
        }
    }
}

impl TableFriction {
    /// The velocities after one step of friction from linear velocity `v` and spin `w`:
    /// the speed drops by `dv` and the spin by `dw`, each clamped at zero so friction
    /// never reverses the motion. `None` for a body at rest (nothing to change).
    pub fn slow(&self, v: Vector, w: f32) -> Option<(Vector, f32)> {
        if v == Vector::ZERO && w == 0.0 {
            return None;
        }
        let speed = v.length();
        let nv = if speed <= self.dv {
            Vector::ZERO
        } else {
            v * (1.0 - self.dv / speed)
        };
        let nw = if w.abs() <= self.dw {
            0.0
        } else {
            w - self.dw * w.signum()
        };
        Some((nv, nw))
    }

    /// Applies one step of friction to `body`; returns whether it was moving. A body at
    /// rest is only read: a mutable access marks it modified, which makes rapier rebuild
    /// its active set and constraint selection on the next step.
    pub fn apply(&self, bodies: &mut RigidBodySet, body: RigidBodyHandle) -> bool {
        let Some(rb) = bodies.get(body) else {
            return false;
        };
        let Some((v, w)) = self.slow(rb.linvel(), rb.angvel()) else {
            return false;
        };
        if let Some(rb) = bodies.get_mut(body) {
            rb.set_linvel(v, true);
            rb.set_angvel(w, true);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier2d::prelude::RigidBodyBuilder;

    fn params() -> StepParams {
        let sc = Scenario::load(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios/dual_arm_large_box.ron"),
        )
        .unwrap();
        StepParams::new(&sc, &crate::scenario::object_props(&sc))
    }

    /// Whether rapier has `body` in its set of bodies modified since the last step
    /// (the flag is private; its `Debug` shows it).
    fn marked_modified(bodies: &RigidBodySet, body: RigidBodyHandle) -> bool {
        format!("{:?}", bodies[body]).contains("IN_MODIFIED_SET")
    }

    #[test]
    fn table_friction_leaves_a_resting_body_unmodified() {
        let p = params();
        let mut bodies = RigidBodySet::new();
        let rest = bodies.insert(RigidBodyBuilder::dynamic());
        let moving = bodies.insert(RigidBodyBuilder::dynamic().linvel(Vector::new(1.0, 0.0)));
        // Inserted bodies are marked; a step clears the marks.
        assert!(marked_modified(&bodies, rest));
        step_once(&mut bodies);
        assert!(!marked_modified(&bodies, rest) && !marked_modified(&bodies, moving));
        assert!(
            !p.table.apply(&mut bodies, rest),
            "a resting body is not slowed"
        );
        assert!(
            !marked_modified(&bodies, rest),
            "a resting body was marked modified"
        );
        assert!(p.table.apply(&mut bodies, moving));
        assert!(marked_modified(&bodies, moving));
        assert!(bodies[moving].linvel().x < 1.0);
    }

    fn step_once(bodies: &mut RigidBodySet) {
        use rapier2d::prelude::*;
        let mut pipeline = PhysicsPipeline::new();
        pipeline.step(
            Vector::ZERO,
            &IntegrationParameters::default(),
            &mut IslandManager::new(),
            &mut BroadPhaseBvh::new(),
            &mut NarrowPhase::new(),
            bodies,
            &mut ColliderSet::new(),
            &mut ImpulseJointSet::new(),
            &mut MultibodyJointSet::new(),
            &mut SoftBodySet::new(),
            &mut CCDSolver::new(),
            &(),
            &(),
        );
    }

    #[test]
    fn table_friction_never_reverses_the_motion() {
        let t = TableFriction { dv: 0.1, dw: 0.2 };
        assert_eq!(t.slow(Vector::ZERO, 0.0), None);
        assert_eq!(
            t.slow(Vector::new(0.05, 0.0), 0.1),
            Some((Vector::ZERO, 0.0))
        );
        let (v, w) = t.slow(Vector::new(0.0, -1.0), -1.0).unwrap();
        assert!((v.y + 0.9).abs() < 1e-6 && v.x == 0.0);
        assert!((w + 0.8).abs() < 1e-6);
    }

    #[test]
    fn an_arms_targets_are_the_link_by_link_targets_for_every_action_and_robot() {
        use crate::scenario::ActiveArms;
        use crate::sim::components::{Arm, Side};
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let dual = Scenario::load(dir.join("scenarios/dual_arm_large_box.ron")).unwrap();
        let single = Scenario::load(dir.join("scenarios/single_arm_small_box.ron")).unwrap();
        let mut independent = dual.clone();
        independent.robot.mirrored = false;
        for sc in [dual, single, independent] {
            let p = StepParams::new(&sc, &crate::scenario::object_props(&sc));
            let arms = Arm::pair(&sc);
            let n = sc.robot.links.len();
            let links: Vec<Link> = (0..2 * n)
                .map(|k| Link {
                    side: if k < n { Side::Right } else { Side::Left },
                    index: (k % n) as u8,
                    body: RigidBodyHandle::invalid(),
                    collider: rapier2d::prelude::ColliderHandle::invalid(),
                    joint: rapier2d::prelude::ImpulseJointHandle::invalid(),
                    half_length: 0.1,
                    radius: 0.03,
                    limits: [-0.3, 2.3],
                    kp: 1.0,
                    kd: 0.1,
                    angle: 0.05 * k as f32 - 0.2,
                    velocity: 0.0,
                    target: 0.0,
                    target_dirty: false,
                })
                .collect();
            for a in 0..p.actions {
                let mut by_arm = links.clone();
                p.set_arm_targets(&arms, &mut by_arm, a);
                for (k, (before, after)) in links.iter().zip(&by_arm).enumerate() {
                    // Link by link: an active joint moves by its digit, an idle one not.
                    let driven = k < n || sc.robot.active_arms == ActiveArms::Both;
                    let expected = if driven {
                        let t = before.angle + p.joint_delta(a, k);
                        (t.clamp(before.limits[0], before.limits[1]), true)
                    } else {
                        (before.target, false)
                    };
                    assert_eq!((after.target, after.target_dirty), expected, "{a} {k}");
                }
            }
        }
    }

    #[test]
    fn joint_delta_reads_base_3_digits_most_significant_first() {
        let p = params();
        assert_eq!(p.driven_joints, 3);
        // Action 0: +Δ everywhere; 26 = 222₃: −Δ everywhere; 5 = 012₃.
        for k in 0..p.links_per_env() {
            assert_eq!(p.joint_delta(0, k), p.delta);
            assert_eq!(p.joint_delta(26, k), -p.delta);
        }
        let five: Vec<f32> = (0..3).map(|k| p.joint_delta(5, k)).collect();
        assert_eq!(five, [p.delta, 0.0, -p.delta]);
        // The mirrored left arm reads the same digits.
        let left: Vec<f32> = (3..6).map(|k| p.joint_delta(5, k)).collect();
        assert_eq!(left, five);
    }
}
