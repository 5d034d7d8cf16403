//! Grasp quality: the Ferrari–Canny ε metric for planar frictional point contacts.
//!
//! # Definition
//!
//! Each contact (point `p`, inward unit normal `n`, tangent `t = n` rotated by +90°)
//! can push on the object with any force in its Coulomb cone. With the normal force
//! set to 1, the cone's two edges are the forces
//!
//! ```text
//! f± = n ± μ t        (normal component 1, tangential ±μ)
//! ```
//!
//! and each gives the planar wrench `w = (f_x, f_y, τ / ρ)` with `τ = (p − c) × f`
//! about the object's centre of mass `c` and `ρ > 0` the object's radius of gyration:
//! the same wrenches as [`closure`](crate::grasp::closure), up to the factor `√(1 + μ²)` that
//! makes the normal component 1. With `μ = 0` both edges coincide and a contact gives
//! one wrench.
//!
//! The **L1 grasp** is the set of wrenches the contacts can apply with normal forces
//! summing to 1: the convex hull `W` of all edge wrenches of all contacts. The
//! Ferrari–Canny quality is
//!
//! ```text
//! ε = radius of the largest ball about the origin inside W
//!   = min over the facets of W of the facet plane's distance to the origin,
//! ```
//!
//! the smallest disturbance wrench (force and torque / ρ, in units of the total normal
//! force) that the worst-placed unit of normal force can just resist. `ε > 0` iff the
//! origin is strictly inside `W`, i.e. iff the contacts are in force closure; a grasp
//! not in closure has `ε = 0`. `ε` is dimensionless (a force over the total normal
//! force), invariant under rigid motions of the contacts together with the centre, and
//! at most `√(1 + μ²)`.
//!
//! # Method
//!
//! `ε` equals the minimum over unit directions `d` of the support function
//! `h(d) = max_k d · w_k`: `h(d) ≥ ε` for every `d` when the ball is inside `W`, with
//! equality at the outward normal of the nearest facet, and `h(d) ≤ 0` for some facet
//! normal when the origin is not strictly inside. So:
//!
//! 1. Non-finite input is an error ([`QualityError`]). Wrenches equal up to
//!    [`QUALITY_MERGE_TOLERANCE`] times the largest wrench norm per coordinate are
//!    merged (repeated manifold points, `μ = 0` edges).
//! 2. Degenerate sets give `ε = 0`: fewer than four distinct wrenches, or all of them
//!    within [`QUALITY_TOLERANCE`] (relative) of one plane, a line or a point (a flat
//!    hull has no interior, so the origin cannot be strictly inside).
//! 3. The hull's facets come from an incremental (beneath–beyond) 3-D hull in `f64`
//!    over buffers reserved once ([`QualityScratch`]), started from quickhull's initial
//!    simplex. For every facet, `h` is evaluated at both unit normals over *all*
//!    wrenches; this does not depend on the hull's winding and any direction only
//!    over-estimates, so the minimum is `ε` exactly when the hull's facets are right.
//!    Should the hull come out broken (numerical trouble on nearly degenerate input:
//!    the facets do not close into a sphere, `V − E + F ≠ 2`), the same minimum is
//!    taken over the normals of every plane through three wrenches, `O(m⁴)` for `m`
//!    wrenches but exact. The tests check the hull against the exhaustive planes and
//!    against `parry3d`'s quickhull.
//! 4. Values at most [`QUALITY_TOLERANCE`] times the largest wrench norm count as the
//!    boundary and give `0`, erring on the side of "not in closure" like
//!    [`is_force_closure`](crate::grasp::closure::is_force_closure).
//!
//! The cost is that of a 3-D hull of `2·n` points for `n` contacts plus `O(n²)`
//! dot products, a few microseconds for a handful of contacts (see `benches/micro.rs`,
//! group `grasp_quality`). [`ferrari_canny`] allocates its buffers on every call;
//! [`ferrari_canny_in`] works in a [`QualityScratch`] reserved once for up to
//! [`MAX_QUALITY_WRENCHES`] wrenches and allocates nothing, which is how the tick's
//! shaped goal reward calls it.
//!
//! Unlike the closure test there is no contact-count limit; on the contacts that
//! [`is_force_closure`](crate::grasp::closure::is_force_closure) considers, `ε > 0` agrees
//! with its verdict except within the two tests' tolerances of the boundary.

use glam::Vec2;

use crate::grasp::closure::{cross, dot, sub, ContactPoint, Wrench, MAX_CLOSURE_CONTACTS};

/// Wrenches a [`QualityScratch::default`] holds without growing: two friction-cone
/// edges for each of [`MAX_CLOSURE_CONTACTS`] contacts.
pub const MAX_QUALITY_WRENCHES: usize = 2 * MAX_CLOSURE_CONTACTS;

/// Relative tolerance of the boundary: an `ε` (or a flatness, see the
/// [module docs](self)) at most this times the largest wrench norm counts as zero.
pub const QUALITY_TOLERANCE: f64 = 1e-9;

/// Wrenches whose coordinates all differ by at most this times the largest wrench
/// norm are merged before the hull is built.
pub const QUALITY_MERGE_TOLERANCE: f64 = 1e-10;

/// Why a grasp quality could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QualityError {
    /// A contact's point or normal has a NaN or infinite coordinate.
    #[error("grasp quality: contact {index} has a non-finite point or normal")]
    NonFiniteContact {
        /// Index of the contact in the slice.
        index: usize,
    },
    /// A contact's normal is the zero vector, so it has no direction.
    #[error("grasp quality: contact {index} has a zero normal")]
    ZeroNormal {
        /// Index of the contact in the slice.
        index: usize,
    },
    /// The object's centre has a NaN or infinite coordinate.
    #[error("grasp quality: the centre ({x}, {y}) is not finite")]
    NonFiniteCentre {
        /// x of the centre given.
        x: f32,
        /// y of the centre given.
        y: f32,
    },
    /// The friction coefficient is negative, NaN or infinite.
    #[error("grasp quality: friction coefficient μ = {0} must be finite and ≥ 0")]
    InvalidFriction(f32),
    /// The radius of gyration is not a finite positive length.
    #[error("grasp quality: radius of gyration {0} must be finite and > 0 (m)")]
    InvalidRadiusOfGyration(f32),
    /// A wrench has a NaN or infinite coordinate.
    #[error("grasp quality: wrench {index} is not finite")]
    NonFiniteWrench {
        /// Index of the wrench in the slice.
        index: usize,
    },
}

/// The friction-cone edge wrenches of `contacts` about `centre` with unit normal
/// force (see the [module docs](self)): two per contact (`n ± μ t`), one when
/// `mu == 0`, in contact order, torques divided by `radius_of_gyration`.
///
/// Normals are re-normalised. Errors: a non-finite point, normal or centre, a zero
/// normal, `mu` negative or not finite, `radius_of_gyration` not finite and positive.
pub fn grasp_wrenches(
    contacts: &[ContactPoint],
    centre: Vec2,
    mu: f32,
    radius_of_gyration: f32,
) -> Result<Vec<Wrench>, QualityError> {
    let mut out = Vec::with_capacity(2 * contacts.len());
    push_grasp_wrenches(&mut out, contacts, centre, mu, radius_of_gyration)?;
    Ok(out)
}

/// [`grasp_wrenches`] appended to `out` (cleared first), which grows only past its
/// capacity.
fn push_grasp_wrenches(
    out: &mut Vec<Wrench>,
    contacts: &[ContactPoint],
    centre: Vec2,
    mu: f32,
    radius_of_gyration: f32,
) -> Result<(), QualityError> {
    out.clear();
    if !centre.is_finite() {
        return Err(QualityError::NonFiniteCentre {
            x: centre.x,
            y: centre.y,
        });
    }
    if !(mu.is_finite() && mu >= 0.0) {
        return Err(QualityError::InvalidFriction(mu));
    }
    if !(radius_of_gyration.is_finite() && radius_of_gyration > 0.0) {
        return Err(QualityError::InvalidRadiusOfGyration(radius_of_gyration));
    }
    let (cx, cy) = (f64::from(centre.x), f64::from(centre.y));
    let mu = f64::from(mu);
    let inv_rho = 1.0 / f64::from(radius_of_gyration);
    for (index, c) in contacts.iter().enumerate() {
        if !(c.point.is_finite() && c.normal.is_finite()) {
            return Err(QualityError::NonFiniteContact { index });
        }
        let (nx, ny) = (f64::from(c.normal.x), f64::from(c.normal.y));
        let nn = nx.hypot(ny);
        if nn == 0.0 {
            return Err(QualityError::ZeroNormal { index });
        }
        let (nx, ny) = (nx / nn, ny / nn);
        let (rx, ry) = (f64::from(c.point.x) - cx, f64::from(c.point.y) - cy);
        let wrench = |fx: f64, fy: f64| [fx, fy, (rx * fy - ry * fx) * inv_rho];
        if mu == 0.0 {
            out.push(wrench(nx, ny));
        } else {
            // t = (−n_y, n_x); f± = n ± μ t.
            out.push(wrench(nx - mu * ny, ny + mu * nx));
            out.push(wrench(nx + mu * ny, ny - mu * nx));
        }
    }
    Ok(())
}

/// The Ferrari–Canny ε of `contacts` holding an object with centre of mass `centre`,
/// friction coefficient `mu` and radius of gyration `radius_of_gyration` (m): the
/// radius of the largest ball about the origin inside the convex hull of the
/// contacts' friction-cone edge wrenches with unit normal force, torques divided by
/// the radius of gyration (L1 grasp; see the [module docs](self)).
///
/// `0` when the contacts are not in force closure (including fewer than two contacts
/// and `mu == 0` with fewer than four). Errors as [`grasp_wrenches`]. Allocates its
/// buffers; [`ferrari_canny_in`] is the same without allocating.
pub fn ferrari_canny(
    contacts: &[ContactPoint],
    centre: Vec2,
    mu: f32,
    radius_of_gyration: f32,
) -> Result<f32, QualityError> {
    let mut scratch = QualityScratch::with_capacity(2 * contacts.len());
    ferrari_canny_in(&mut scratch, contacts, centre, mu, radius_of_gyration)
}

/// [`ferrari_canny`] in `scratch`'s buffers: bit for bit the same value, and no
/// allocation while the contacts' wrenches fit the scratch's capacity
/// ([`MAX_QUALITY_WRENCHES`] for [`QualityScratch::default`]).
pub fn ferrari_canny_in(
    scratch: &mut QualityScratch,
    contacts: &[ContactPoint],
    centre: Vec2,
    mu: f32,
    radius_of_gyration: f32,
) -> Result<f32, QualityError> {
    let mut ws = std::mem::take(&mut scratch.input);
    let r = push_grasp_wrenches(&mut ws, contacts, centre, mu, radius_of_gyration)
        .and_then(|()| epsilon_in(scratch, &ws));
    scratch.input = ws;
    Ok(r? as f32)
}

/// The radius of the largest ball about the origin inside the convex hull of
/// `wrenches` (any magnitudes; the origin itself may be one of them), or `0` when the
/// origin is not strictly inside (within [`QUALITY_TOLERANCE`] relative to the
/// largest wrench norm) or the hull is flat or has fewer than four distinct points.
///
/// Error: a wrench with a non-finite coordinate.
pub fn ferrari_canny_wrenches(wrenches: &[Wrench]) -> Result<f64, QualityError> {
    epsilon_in(&mut QualityScratch::with_capacity(wrenches.len()), wrenches)
}

/// Buffers of the ε computation ([`ferrari_canny_in`]), reserved once: the wrenches,
/// the merged wrenches, the hull's facets and its horizon. `Default` reserves room for
/// [`MAX_QUALITY_WRENCHES`] wrenches (about 40 KiB).
#[derive(Debug, Clone)]
pub struct QualityScratch {
    input: Vec<Wrench>,
    points: Vec<Wrench>,
    facets: Vec<Facet>,
    horizon: Vec<[u16; 2]>,
    used: Vec<bool>,
}

impl Default for QualityScratch {
    fn default() -> Self {
        Self::with_capacity(MAX_QUALITY_WRENCHES)
    }
}

impl QualityScratch {
    /// Buffers for up to `wrenches` wrenches (they grow past it, allocating).
    pub fn with_capacity(wrenches: usize) -> Self {
        let m = wrenches.max(4);
        Self {
            input: Vec::with_capacity(m),
            points: Vec::with_capacity(m),
            // A hull of m points has at most 2m − 4 facets; a step adds at most m more
            // before the dead ones go.
            facets: Vec::with_capacity(3 * m),
            horizon: Vec::with_capacity(3 * m),
            used: Vec::with_capacity(m),
        }
    }
}

/// A hull facet: vertex indices (counter-clockwise seen from outside), the outward
/// normal (not unit) and its offset `n · v₀`.
#[derive(Debug, Clone, Copy)]
struct Facet {
    v: [u16; 3],
    n: Wrench,
    d: f64,
    visible: bool,
}

impl Facet {
    fn new(ws: &[Wrench], v: [u16; 3]) -> Self {
        let [a, b, c] = v.map(|i| ws[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        Self {
            v,
            n,
            d: dot(n, a),
            visible: false,
        }
    }
}

/// [`ferrari_canny_wrenches`] in `scratch`.
fn epsilon_in(scratch: &mut QualityScratch, wrenches: &[Wrench]) -> Result<f64, QualityError> {
    if let Some(index) = wrenches
        .iter()
        .position(|w| !w.iter().all(|x| x.is_finite()))
    {
        return Err(QualityError::NonFiniteWrench { index });
    }
    let scale = wrenches.iter().map(|&w| norm(w)).fold(0.0, f64::max);
    if scale == 0.0 {
        return Ok(0.0);
    }
    merge_into(
        &mut scratch.points,
        wrenches,
        QUALITY_MERGE_TOLERANCE * scale,
    );
    let tol = QUALITY_TOLERANCE * scale;
    let ws = &scratch.points;
    let Some(simplex) = initial_simplex(ws, tol) else {
        return Ok(0.0);
    };
    let signed = if build_hull(ws, simplex, tol, &mut scratch.facets, &mut scratch.horizon)
        && closes(ws.len(), &scratch.facets, &mut scratch.used)
    {
        let mut best = f64::INFINITY;
        for f in &scratch.facets {
            let [a, b, c] = f.v.map(|i| ws[i as usize]);
            best = best.min(plane_support(ws, a, b, c));
        }
        best
    } else {
        exhaustive_signed(ws)
    };
    Ok(if signed > tol { signed } else { 0.0 })
}

/// Builds the convex hull of `ws` into `facets` from the non-flat `simplex`, adding the
/// other points in order (a point within `tol` of the hull counts as on it). `false`
/// when the point count does not fit the facets' `u16` indices.
fn build_hull(
    ws: &[Wrench],
    simplex: [usize; 4],
    tol: f64,
    facets: &mut Vec<Facet>,
    horizon: &mut Vec<[u16; 2]>,
) -> bool {
    facets.clear();
    if ws.len() > usize::from(u16::MAX) {
        return false;
    }
    let [i0, i1, i2, i3] = simplex.map(|i| i as u16);
    let apex = ws[simplex[3]];
    let base = Facet::new(ws, [i0, i1, i2]);
    // Orient the base away from the apex, then every side face follows.
    let [i1, i2] = if dot(base.n, apex) - base.d > 0.0 {
        [i2, i1]
    } else {
        [i1, i2]
    };
    for v in [[i0, i1, i2], [i0, i3, i1], [i1, i3, i2], [i2, i3, i0]] {
        facets.push(Facet::new(ws, v));
    }
    for (p, &w) in ws.iter().enumerate() {
        if simplex.contains(&p) {
            continue;
        }
        let mut any = false;
        for f in facets.iter_mut() {
            f.visible = dot(f.n, w) - f.d > tol * norm(f.n);
            any |= f.visible;
        }
        if !any {
            continue;
        }
        // The horizon: edges of visible facets whose twin belongs to a hidden one.
        horizon.clear();
        for f in facets.iter().filter(|f| f.visible) {
            for k in 0..3 {
                let (a, b) = (f.v[k], f.v[(k + 1) % 3]);
                let twin_visible = facets
                    .iter()
                    .filter(|g| g.visible)
                    .any(|g| (0..3).any(|j| g.v[j] == b && g.v[(j + 1) % 3] == a));
                if !twin_visible {
                    horizon.push([a, b]);
                }
            }
        }
        facets.retain(|f| !f.visible);
        for &[a, b] in horizon.iter() {
            facets.push(Facet::new(ws, [a, b, p as u16]));
        }
    }
    true
}

/// True when `facets` close into a sphere: every directed edge has its reverse and
/// `V − E + F = 2` over the vertices they use (`used` is scratch for `m` points).
fn closes(m: usize, facets: &[Facet], used: &mut Vec<bool>) -> bool {
    used.clear();
    used.resize(m, false);
    for f in facets {
        for k in 0..3 {
            let (a, b) = (f.v[k], f.v[(k + 1) % 3]);
            used[usize::from(a)] = true;
            let twins = facets
                .iter()
                .filter(|g| (0..3).any(|j| g.v[j] == b && g.v[(j + 1) % 3] == a))
                .count();
            if twins != 1 {
                return false;
            }
        }
    }
    let v = used.iter().filter(|&&u| u).count() as i64;
    let f = facets.len() as i64;
    // Each edge is counted by its two facets.
    let e = 3 * f / 2;
    3 * f % 2 == 0 && v - e + f == 2
}

#[inline]
fn norm(a: Wrench) -> f64 {
    dot(a, a).sqrt()
}

/// `ws` without near-duplicates (all coordinates within `tol`) into `out`, first
/// occurrences kept in order.
fn merge_into(out: &mut Vec<Wrench>, ws: &[Wrench], tol: f64) {
    out.clear();
    for &w in ws {
        let dup = out
            .iter()
            .any(|&v| (0..3).all(|k| (v[k] - w[k]).abs() <= tol));
        if !dup {
            out.push(w);
        }
    }
}

/// Quickhull's initial simplex of `ws`, as indices: `ws[0]`, the point farthest from
/// it, the one farthest from their line, the one farthest from the plane of the three;
/// `None` when every point lies within `tol` of one plane (or line, or point), or
/// there are fewer than four.
fn initial_simplex(ws: &[Wrench], tol: f64) -> Option<[usize; 4]> {
    if ws.len() < 4 {
        return None;
    }
    let p0 = ws[0];
    let farthest = |key: &dyn Fn(Wrench) -> f64| {
        ws.iter()
            .enumerate()
            .map(|(i, &w)| (key(w), i))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
    };
    let (d1, i1) = farthest(&|w| norm(sub(w, p0)));
    if d1 <= tol {
        return None;
    }
    let u = sub(ws[i1], p0);
    let (a2, i2) = farthest(&|w| norm(cross(u, sub(w, p0))));
    // |u × (w − p0)| / |u| is the distance from the line.
    if a2 / d1 <= tol {
        return None;
    }
    let n = cross(u, sub(ws[i2], p0));
    let nn = norm(n);
    let (d3, i3) = farthest(&|w| dot(n, sub(w, p0)).abs() / nn);
    (d3 > tol).then_some([0, i1, i2, i3])
}

/// True when every point of `ws` lies within `tol` of one plane (or line, or point).
#[cfg(test)]
fn is_flat(ws: &[Wrench], tol: f64) -> bool {
    initial_simplex(ws, tol).is_none()
}

/// `ws` without near-duplicates (all coordinates within `tol`).
#[cfg(test)]
fn merged(ws: &[Wrench], tol: f64) -> Vec<Wrench> {
    let mut out = Vec::new();
    merge_into(&mut out, ws, tol);
    out
}

/// `min(h(n̂), h(−n̂))` for the unit normal `n̂` of the plane through `a`, `b`, `c`,
/// where `h(d) = max_k d · w_k`; `+∞` for a degenerate (or overflowing) triangle.
fn plane_support(ws: &[Wrench], a: Wrench, b: Wrench, c: Wrench) -> f64 {
    let n = cross(sub(b, a), sub(c, a));
    let nn = norm(n);
    if nn == 0.0 || !nn.is_finite() {
        return f64::INFINITY;
    }
    let (mut hi, mut lo) = (f64::NEG_INFINITY, f64::INFINITY);
    for &w in ws {
        let s = dot(n, w);
        hi = hi.max(s);
        lo = lo.min(s);
    }
    // h(n̂) = hi / |n|, h(−n̂) = −lo / |n|.
    hi.min(-lo) / nn
}

/// The signed ε (negative when the origin is outside) over the normals of all planes
/// through three of `ws`: exact whatever the hull does, `O(m⁴)`.
fn exhaustive_signed(ws: &[Wrench]) -> f64 {
    let mut best = f64::INFINITY;
    for i in 0..ws.len() {
        for j in i + 1..ws.len() {
            for k in j + 1..ws.len() {
                best = best.min(plane_support(ws, ws[i], ws[j], ws[k]));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random points from a small xorshift generator, in [−1, 1]³ with z scaled.
    fn random_points(state: &mut u64, n: usize, shift: Wrench) -> Vec<Wrench> {
        let mut next = || {
            *state ^= *state << 13;
            *state ^= *state >> 7;
            *state ^= *state << 17;
            (*state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        (0..n)
            .map(|_| [next() + shift[0], next() + shift[1], next() + shift[2]])
            .collect()
    }

    /// The hull's ε over `ws` and whether the hull closed (no fallback).
    fn hull_epsilon(ws: &[Wrench]) -> (f64, bool) {
        let mut scratch = QualityScratch::with_capacity(ws.len());
        let scale = ws.iter().map(|&w| norm(w)).fold(0.0, f64::max);
        merge_into(&mut scratch.points, ws, QUALITY_MERGE_TOLERANCE * scale);
        let tol = QUALITY_TOLERANCE * scale;
        let simplex = initial_simplex(&scratch.points, tol).expect("not flat");
        let built = build_hull(
            &scratch.points,
            simplex,
            tol,
            &mut scratch.facets,
            &mut scratch.horizon,
        );
        let closed = built && closes(scratch.points.len(), &scratch.facets, &mut scratch.used);
        (ferrari_canny_wrenches(ws).unwrap(), closed)
    }

    #[test]
    fn hull_path_matches_exhaustive_planes_and_parry() {
        use parry3d_f64::math::Vector as HullPoint;
        use parry3d_f64::transformation::try_convex_hull;
        let mut state = 0x9E37_79B9_7F4A_7C15;
        let mut inside = 0;
        for trial in 0..600 {
            let n = 4 + trial % 29;
            let s = 0.6 * ((trial % 7) as f64 / 6.0);
            let ws = random_points(&mut state, n, [s, -s, 0.5 * s]);
            let (eps, closed) = hull_epsilon(&ws);
            // The comparison is of the hull path, not of the fallback against itself.
            assert!(closed, "trial {trial}: the hull did not close for {ws:?}");
            let reference = exhaustive_signed(&ws).max(0.0);
            assert!(
                (eps - reference).abs() <= 1e-12,
                "trial {trial}: hull {eps} exhaustive {reference} for {ws:?}"
            );
            // parry's quickhull: the same facet planes, so the same minimum.
            let points: Vec<HullPoint> = ws
                .iter()
                .map(|w| HullPoint::new(w[0], w[1], w[2]))
                .collect();
            let (vertices, triangles) = try_convex_hull(&points).expect("parry hull");
            let parry = triangles
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| {
                        let v = vertices[i as usize];
                        [v.x, v.y, v.z]
                    });
                    plane_support(&ws, a, b, c)
                })
                .fold(f64::INFINITY, f64::min)
                .max(0.0);
            let parry = if parry > QUALITY_TOLERANCE * 2.0 {
                parry
            } else {
                0.0
            };
            assert!(
                (eps - parry).abs() <= 1e-12,
                "trial {trial}: hull {eps} parry {parry}"
            );
            inside += (eps > 0.0) as usize;
        }
        assert!(inside > 150 && inside < 550, "inside {inside}");
    }

    /// Grasp-like wrench sets are full of coplanar points (contacts on one face share a
    /// normal): the hull still closes and agrees with the exhaustive planes.
    #[test]
    fn coplanar_grasp_wrenches() {
        let mut state = 0x0123_4567_89AB_CDEF_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let normals = [
            Vec2::new(1.0, 0.0),
            Vec2::new(-1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(0.0, -1.0),
        ];
        let (mut closed_all, mut inside) = (0, 0);
        for trial in 0..400 {
            let n = 2 + trial % 15;
            let contacts: Vec<ContactPoint> = (0..n)
                .map(|_| {
                    let face = (next() * 4.0) as usize % 4;
                    let along = (next() * 2.0 - 1.0) as f32 * 0.08;
                    // Inward normal −outward; the point on that face of a 0.16 m box.
                    let out = normals[face];
                    let point = out * 0.08 + out.perp() * along;
                    // Several contacts on a face at the same point: duplicates.
                    let point = if trial % 5 == 0 { out * 0.08 } else { point };
                    ContactPoint {
                        point,
                        normal: -out,
                    }
                })
                .collect();
            let ws = grasp_wrenches(&contacts, Vec2::ZERO, 0.3, 0.065).unwrap();
            let scale = ws.iter().map(|&w| norm(w)).fold(0.0, f64::max);
            let pts = merged(&ws, QUALITY_MERGE_TOLERANCE * scale);
            if initial_simplex(&pts, QUALITY_TOLERANCE * scale).is_none() {
                assert_eq!(ferrari_canny_wrenches(&ws).unwrap(), 0.0);
                continue;
            }
            let (eps, closed) = hull_epsilon(&ws);
            closed_all += closed as usize;
            let reference = exhaustive_signed(&pts);
            let reference = if reference > QUALITY_TOLERANCE * scale {
                reference
            } else {
                0.0
            };
            assert!(
                (eps - reference).abs() <= 1e-12,
                "trial {trial}: hull {eps} exhaustive {reference}"
            );
            inside += (eps > 0.0) as usize;
        }
        assert!(closed_all > 300, "closed {closed_all}");
        assert!(inside > 50, "inside {inside}");
    }

    #[test]
    fn scratch_reuse_is_bit_identical_and_does_not_grow() {
        let mut scratch = QualityScratch::default();
        let caps = (
            scratch.input.capacity(),
            scratch.points.capacity(),
            scratch.facets.capacity(),
            scratch.horizon.capacity(),
            scratch.used.capacity(),
        );
        let mut state = 0xDEAD_BEEF_u64;
        for trial in 0..50 {
            let n = 2 + trial % MAX_CLOSURE_CONTACTS.min(40);
            let contacts: Vec<ContactPoint> = random_points(&mut state, n, [0.0; 3])
                .iter()
                .map(|w| ContactPoint {
                    point: Vec2::new(w[0] as f32, w[1] as f32) * 0.1,
                    normal: -Vec2::new(w[0] as f32, w[1] as f32 + 0.01),
                })
                .collect();
            let a = ferrari_canny(&contacts, Vec2::ZERO, 0.3, 0.07).unwrap();
            let b = ferrari_canny_in(&mut scratch, &contacts, Vec2::ZERO, 0.3, 0.07).unwrap();
            assert_eq!(a.to_bits(), b.to_bits(), "trial {trial}");
        }
        let full: Vec<ContactPoint> = (0..MAX_CLOSURE_CONTACTS)
            .map(|i| {
                let a = i as f32 * 0.7;
                ContactPoint {
                    point: Vec2::new(a.cos(), a.sin()) * 0.1,
                    normal: -Vec2::new(a.cos(), a.sin()),
                }
            })
            .collect();
        let e = ferrari_canny_in(&mut scratch, &full, Vec2::ZERO, 0.3, 0.07).unwrap();
        assert!(e > 0.0);
        let after = (
            scratch.input.capacity(),
            scratch.points.capacity(),
            scratch.facets.capacity(),
            scratch.horizon.capacity(),
            scratch.used.capacity(),
        );
        assert_eq!(caps, after);
    }

    #[test]
    fn octahedron_and_tetrahedron() {
        let oct = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let e = ferrari_canny_wrenches(&oct).unwrap();
        assert!((e - 1.0 / 3f64.sqrt()).abs() < 1e-12, "{e}");
        assert!((exhaustive_signed(&oct) - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        // The simplex e1, e2, e3, v = −(1,1,1). Facet e1 e2 e3 is x + y + z = 1, at
        // 1/√3. Facet e2 e3 v: (e3 − e2) × (v − e2) = (0,−1,1) × (−1,−2,−1) = (3,−1,−1);
        // e1 gives 3 > −1 = the facet's value, so the outward normal is (−3,1,1)/√11
        // and the offset (−3,1,1)·e2/√11 = 1/√11 < 1/√3; the other two are symmetric.
        let tet = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [-1.0, -1.0, -1.0],
        ];
        // Facet through e2, e3, −1: normal ∝ (e3 − e2) × (−1 − e2) = (0,−1,1) × (−1,−2,−1)
        // = (1 + 2, −1 − 0, 0 − 1) = (3, −1, −1) → pointing away from e1? d·e1 = 3 > d·e2
        // = −1, so the outward normal is (−3, 1, 1)/√11 with offset 1/√11.
        let e = ferrari_canny_wrenches(&tet).unwrap();
        assert!((e - 1.0 / 11f64.sqrt()).abs() < 1e-12, "{e}");
        // Origin on a facet, outside, flat, too few: 0.
        assert_eq!(ferrari_canny_wrenches(&oct[..5]).unwrap(), 0.0);
        assert_eq!(
            ferrari_canny_wrenches(&[
                [1.0, 0.0, 0.0],
                [2.0, 1.0, 0.0],
                [2.0, 0.0, 1.0],
                [3.0, 1.0, 1.0]
            ])
            .unwrap(),
            0.0
        );
        assert_eq!(ferrari_canny_wrenches(&oct[..4]).unwrap(), 0.0);
        assert_eq!(ferrari_canny_wrenches(&tet[..3]).unwrap(), 0.0);
        assert_eq!(ferrari_canny_wrenches(&[]).unwrap(), 0.0);
        assert_eq!(ferrari_canny_wrenches(&[[0.0; 3]; 5]).unwrap(), 0.0);
    }

    #[test]
    fn duplicates_and_errors() {
        let oct = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let mut dup = oct.to_vec();
        dup.extend_from_slice(&oct);
        dup.push([1.0 + 1e-13, 0.0, 0.0]);
        dup.push([0.0; 3]);
        let e = ferrari_canny_wrenches(&dup).unwrap();
        assert!((e - 1.0 / 3f64.sqrt()).abs() < 1e-12, "{e}");
        assert_eq!(merged(&dup, 1e-10).len(), 7);
        let mut bad = oct.to_vec();
        bad[3][2] = f64::NAN;
        assert_eq!(
            ferrari_canny_wrenches(&bad),
            Err(QualityError::NonFiniteWrench { index: 3 })
        );
        bad[3][2] = f64::INFINITY;
        assert!(ferrari_canny_wrenches(&bad).is_err());
    }

    #[test]
    fn flatness() {
        let flat = [
            [1.0, 0.0, 0.5],
            [-1.0, 0.0, 0.5],
            [0.0, 1.0, 0.5],
            [0.0, -1.0, 0.5 + 1e-12],
        ];
        assert!(is_flat(&flat, 1e-9));
        let raised = [flat[0], flat[1], flat[2], [0.0, -1.0, 0.5 + 1e-6]];
        assert!(!is_flat(&raised, 1e-9));
        assert!(is_flat(
            &[
                [1.0, 1.0, 1.0],
                [2.0, 2.0, 2.0],
                [3.0, 3.0, 3.0],
                [4.0, 4.0, 4.0]
            ],
            1e-9
        ));
        assert!(is_flat(&[[1.0, 1.0, 1.0]; 4], 1e-9));
    }
}
