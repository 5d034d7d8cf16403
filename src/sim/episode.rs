//! What one episode's physics is: its draw of the uncertain parameters
//! ([`EpisodePhysics`], drawn by [`crate::sim::noise`]) and the table friction that follows
//! from it ([`TableFriction`]), held by each env's object ([`crate::sim::components::Object`]).

use crate::scenario::{ObjectProps, PhysicsSpec, Scenario};

/// The physical parameters of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodePhysics {
    /// Table–object friction.
    pub mu_table: f32,
    /// Robot–object friction (every contact of the robot, in the physics).
    pub mu_robot: f32,
    /// Object mass, kg.
    pub mass: f32,
}

impl EpisodePhysics {
    /// The scenario's own values.
    pub fn nominal(sc: &Scenario) -> EpisodePhysics {
        EpisodePhysics {
            mu_table: sc.physics.mu_table,
            mu_robot: sc.physics.mu_robot,
            mass: sc.object.mass,
        }
    }
}

/// Top-down Coulomb friction between the table and the object, as the velocity it takes
/// off in one physics step (uniform pressure over the footprint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableFriction {
    /// Linear speed lost per step, μ g dt, m/s.
    pub dv: f32,
    /// Spin lost per step, μ m g r_f dt / I (r_f the footprint's mean lever arm), rad/s.
    pub dw: f32,
}

impl TableFriction {
    /// The table friction of coefficient `mu` on an object of properties `object`
    /// (nominal mass: a heavier episode's object has proportionally more inertia, so the
    /// ratio, and the spin lost, stay).
    pub fn new(mu: f32, p: &PhysicsSpec, object: &ObjectProps) -> TableFriction {
        TableFriction {
            dv: mu * p.gravity * p.dt,
            dw: mu * object.mass * p.gravity * object.friction_radius * p.dt
                / object.inertia.max(1e-12),
        }
    }
}
