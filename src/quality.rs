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
//! the same wrenches as [`closure`](crate::closure), up to the factor `√(1 + μ²)` that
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
//! 3. The hull's facets come from `parry3d_f64::transformation::try_convex_hull`
//!    (quickhull, `f64`). For every facet, `h` is evaluated at both unit normals
//!    over *all* wrenches; this does not depend on the hull's winding and any
//!    direction only over-estimates, so the minimum is `ε` exactly when the hull's
//!    facets are right. Should the hull fail (numerical trouble on nearly degenerate
//!    input), the same minimum is taken over the normals of every plane through three
//!    wrenches, `O(m⁴)` for `m` wrenches but exact.
//! 4. Values at most [`QUALITY_TOLERANCE`] times the largest wrench norm count as the
//!    boundary and give `0`, erring on the side of "not in closure" like
//!    [`is_force_closure`](crate::closure::is_force_closure).
//!
//! The cost is that of a 3-D hull of `2·n` points for `n` contacts plus `O(n²)`
//! dot products, a few microseconds for a handful of contacts (see `benches/micro.rs`,
//! group `grasp_quality`). It allocates and is meant for once per goal state, not
//! for the per-tick path.
//!
//! Unlike the closure test there is no contact-count limit; on the contacts that
//! [`is_force_closure`](crate::closure::is_force_closure) considers, `ε > 0` agrees
//! with its verdict except within the two tests' tolerances of the boundary.

use glam::Vec2;
use parry3d_f64::math::Vector as HullPoint;
use parry3d_f64::transformation::try_convex_hull;

use crate::closure::{cross, dot, sub, ContactPoint, Wrench};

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
    let mut out = Vec::with_capacity(2 * contacts.len());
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
    Ok(out)
}

/// The Ferrari–Canny ε of `contacts` holding an object with centre of mass `centre`,
/// friction coefficient `mu` and radius of gyration `radius_of_gyration` (m): the
/// radius of the largest ball about the origin inside the convex hull of the
/// contacts' friction-cone edge wrenches with unit normal force, torques divided by
/// the radius of gyration (L1 grasp; see the [module docs](self)).
///
/// `0` when the contacts are not in force closure (including fewer than two contacts
/// and `mu == 0` with fewer than four). Errors as [`grasp_wrenches`]. Allocates; meant
/// for once per goal state.
pub fn ferrari_canny(
    contacts: &[ContactPoint],
    centre: Vec2,
    mu: f32,
    radius_of_gyration: f32,
) -> Result<f32, QualityError> {
    let ws = grasp_wrenches(contacts, centre, mu, radius_of_gyration)?;
    Ok(ferrari_canny_wrenches(&ws)? as f32)
}

/// The radius of the largest ball about the origin inside the convex hull of
/// `wrenches` (any magnitudes; the origin itself may be one of them), or `0` when the
/// origin is not strictly inside (within [`QUALITY_TOLERANCE`] relative to the
/// largest wrench norm) or the hull is flat or has fewer than four distinct points.
///
/// Error: a wrench with a non-finite coordinate.
pub fn ferrari_canny_wrenches(wrenches: &[Wrench]) -> Result<f64, QualityError> {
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
    let ws = merged(wrenches, QUALITY_MERGE_TOLERANCE * scale);
    let tol = QUALITY_TOLERANCE * scale;
    if ws.len() < 4 || is_flat(&ws, tol) {
        return Ok(0.0);
    }
    let points: Vec<HullPoint> = ws
        .iter()
        .map(|w| HullPoint::new(w[0], w[1], w[2]))
        .collect();
    let signed = match try_convex_hull(&points) {
        Ok((vertices, triangles)) if !triangles.is_empty() => {
            let mut best = f64::INFINITY;
            for t in &triangles {
                let [a, b, c] = t.map(|i| {
                    let v = vertices[i as usize];
                    [v.x, v.y, v.z]
                });
                best = best.min(plane_support(&ws, a, b, c));
            }
            best
        }
        _ => exhaustive_signed(&ws),
    };
    Ok(if signed > tol { signed } else { 0.0 })
}

#[inline]
fn norm(a: Wrench) -> f64 {
    dot(a, a).sqrt()
}

/// `ws` without near-duplicates (all coordinates within `tol`), first occurrences
/// kept in order.
fn merged(ws: &[Wrench], tol: f64) -> Vec<Wrench> {
    let mut out: Vec<Wrench> = Vec::with_capacity(ws.len());
    for &w in ws {
        let dup = out
            .iter()
            .any(|&v| (0..3).all(|k| (v[k] - w[k]).abs() <= tol));
        if !dup {
            out.push(w);
        }
    }
    out
}

/// True when every point of `ws` lies within `tol` of one plane (or line, or point),
/// tested with quickhull's initial simplex: the point farthest from `ws[0]`, then the
/// one farthest from their line, then the one farthest from the plane of the three.
fn is_flat(ws: &[Wrench], tol: f64) -> bool {
    let p0 = ws[0];
    let farthest = |key: &dyn Fn(Wrench) -> f64| {
        ws.iter().map(|&w| (key(w), w)).fold(
            (f64::NEG_INFINITY, p0),
            |a, b| if b.0 > a.0 { b } else { a },
        )
    };
    let (d1, p1) = farthest(&|w| norm(sub(w, p0)));
    if d1 <= tol {
        return true;
    }
    let u = sub(p1, p0);
    let (a2, p2) = farthest(&|w| norm(cross(u, sub(w, p0))));
    // |u × (w − p0)| / |u| is the distance from the line.
    if a2 / d1 <= tol {
        return true;
    }
    let n = cross(u, sub(p2, p0));
    let nn = norm(n);
    let (d3, _) = farthest(&|w| dot(n, sub(w, p0)).abs() / nn);
    d3 <= tol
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

    #[test]
    fn hull_path_matches_exhaustive_planes() {
        let mut state = 0x9E37_79B9_7F4A_7C15;
        let (mut inside, mut hulls) = (0, 0);
        for trial in 0..600 {
            let n = 4 + trial % 29;
            let s = 0.6 * ((trial % 7) as f64 / 6.0);
            let ws = random_points(&mut state, n, [s, -s, 0.5 * s]);
            let points: Vec<HullPoint> = ws
                .iter()
                .map(|w| HullPoint::new(w[0], w[1], w[2]))
                .collect();
            hulls += try_convex_hull(&points).is_ok() as usize;
            let eps = ferrari_canny_wrenches(&ws).unwrap();
            let reference = exhaustive_signed(&ws).max(0.0);
            assert!(
                (eps - reference).abs() <= 1e-12,
                "trial {trial}: hull {eps} exhaustive {reference} for {ws:?}"
            );
            inside += (eps > 0.0) as usize;
        }
        assert!(inside > 150 && inside < 550, "inside {inside}");
        // The comparison is of the hull path, not of the fallback against itself.
        assert_eq!(hulls, 600);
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
