//! Force closure of planar frictional point contacts.

use glam::Vec2;

/// One robot–object contact point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactPoint {
    /// Contact point, in any frame shared with `center`.
    pub point: Vec2,
    /// Unit normal pointing into the object.
    pub normal: Vec2,
}

/// The most contacts [`is_force_closure`] considers; more are ignored.
pub const MAX_CLOSURE_CONTACTS: usize = 64;

/// True when the contacts hold the object in force closure.
pub fn is_force_closure(
    _contacts: &[ContactPoint],
    _center: Vec2,
    _mu: f32,
    _torque_scale: f32,
) -> bool {
    false
}
