//! Hand-checked and randomised tests of the planar force-closure test.

use glam::Vec2;
use wholearm::closure::{contact_wrenches, is_force_closure, ContactPoint, MAX_CLOSURE_CONTACTS};
use wholearm::eval::Evaluation;

const TORQUE_SCALES: [f32; 4] = [0.01, 0.1, 1.0, 10.0];

fn cp(px: f32, py: f32, nx: f32, ny: f32) -> ContactPoint {
    ContactPoint {
        point: Vec2::new(px, py),
        normal: Vec2::new(nx, ny),
    }
}

/// Small deterministic PRNG (SplitMix64) so the tests need no extra crates.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    fn range(&mut self, lo: f64, hi: f64) -> f32 {
        (lo + (hi - lo) * self.unit()) as f32
    }

    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize
    }
}

/// A random contact on the boundary of the axis-aligned box centred at `c` with
/// half-extents `h`, normal pointing into the box. Corners are avoided.
fn box_contact(rng: &mut Rng, c: Vec2, h: Vec2) -> ContactPoint {
    let t = rng.range(-0.98, 0.98);
    let (p, n) = match rng.below(4) {
        0 => (Vec2::new(h.x, t * h.y), Vec2::new(-1.0, 0.0)),
        1 => (Vec2::new(-h.x, t * h.y), Vec2::new(1.0, 0.0)),
        2 => (Vec2::new(t * h.x, h.y), Vec2::new(0.0, -1.0)),
        _ => (Vec2::new(t * h.x, -h.y), Vec2::new(0.0, 1.0)),
    };
    ContactPoint {
        point: c + p,
        normal: n,
    }
}

/// Applies the rigid motion "rotate by `angle` about the origin, then translate".
fn moved(
    contacts: &[ContactPoint],
    center: Vec2,
    angle: f32,
    shift: Vec2,
) -> (Vec<ContactPoint>, Vec2) {
    let rot = Vec2::from_angle(angle);
    let moved = contacts
        .iter()
        .map(|c| ContactPoint {
            point: rot.rotate(c.point) + shift,
            normal: rot.rotate(c.normal),
        })
        .collect();
    (moved, rot.rotate(center) + shift)
}

// --- Reference sets -------------------------------------------------------------

/// Unit box centred at the origin, squeezed through the centre from the right and
/// the left faces.
fn antipodal_pair() -> Vec<ContactPoint> {
    vec![cp(1.0, 0.0, -1.0, 0.0), cp(-1.0, 0.0, 1.0, 0.0)]
}

/// Four frictionless contacts closing the square of half-size 1 (centre 0).
///
/// Wrench w = (n, τ) with τ = p × n:
///   right  (1,  0.5) n=(-1, 0): τ = 1·0 − 0.5·(−1)      = +0.5 → (−1, 0, +0.5)
///   left   (−1, −0.5) n=(1, 0): τ = (−1)·0 − (−0.5)·1   = +0.5 → ( 1, 0, +0.5)
///   top    (0.5, 1)  n=(0, −1): τ = 0.5·(−1) − 1·0      = −0.5 → ( 0, −1, −0.5)
///   bottom (−0.5, −1) n=(0, 1): τ = (−0.5)·1 − (−1)·0   = −0.5 → ( 0, 1, −0.5)
/// The four sum to zero with all weights 1, and the first three are independent
/// (det = −1), so the null space of the 3×4 matrix is spanned by (1, 1, 1, 1):
/// strictly positive, hence the four wrenches positively span R³. Physically the
/// left/right pushes make a counter-clockwise couple and the top/bottom pushes a
/// clockwise one.
fn four_frictionless_closing() -> Vec<ContactPoint> {
    vec![
        cp(1.0, 0.5, -1.0, 0.0),
        cp(-1.0, -0.5, 1.0, 0.0),
        cp(0.5, 1.0, 0.0, -1.0),
        cp(-0.5, -1.0, 0.0, 1.0),
    ]
}

/// Like [`four_frictionless_closing`] but with the top/bottom offsets mirrored:
/// all four torques are +0.5, so d = (0, 0, 1) has d·w > 0 for every wrench and
/// nothing can resist a clockwise torque.
fn four_frictionless_same_torque_sign() -> Vec<ContactPoint> {
    vec![
        cp(1.0, 0.5, -1.0, 0.0),
        cp(-1.0, -0.5, 1.0, 0.0),
        cp(-0.5, 1.0, 0.0, -1.0),
        cp(0.5, -1.0, 0.0, 1.0),
    ]
}

/// A disc of radius `r` at `c` squeezed by the torso from below and two arms from
/// the upper left and upper right: contacts at 270°, 30° and 150°, normals through
/// the centre.
fn squeezed_disc(c: Vec2, r: f32) -> Vec<ContactPoint> {
    [270f32, 30.0, 150.0]
        .iter()
        .map(|deg| {
            let dir = Vec2::from_angle(deg.to_radians());
            ContactPoint {
                point: c + r * dir,
                normal: -dir,
            }
        })
        .collect()
}

fn closes_for_all_scales(contacts: &[ContactPoint], center: Vec2, mu: f32) -> bool {
    let first = is_force_closure(contacts, center, mu, TORQUE_SCALES[0]);
    for &s in &TORQUE_SCALES[1..] {
        assert_eq!(
            is_force_closure(contacts, center, mu, s),
            first,
            "answer changed with torque scale {s} for {contacts:?}"
        );
    }
    first
}

// --- Hand-checked cases ------------------------------------------------------------

#[test]
fn antipodal_pair_closes_only_with_friction() {
    let c = antipodal_pair();
    // The wrenches (∓cosθ, ±sinθ, ±sinθ)… sum to zero with rank 3 for any θ > 0.
    for mu in [0.3, 0.01, 1.0, 5.0] {
        assert!(closes_for_all_scales(&c, Vec2::ZERO, mu), "mu = {mu}");
    }
    // Frictionless: two opposite forces, rank 1.
    assert!(!closes_for_all_scales(&c, Vec2::ZERO, 0.0));
}

#[test]
fn antipodal_pair_off_centre_line_closes_within_friction_cone() {
    // Contacts (1, y0) and (−1, −y0): the line joining them has slope y0. It lies in
    // both friction cones (closure) iff |y0| < μ.
    let mu = 0.3;
    for (y0, expect) in [(0.2, true), (-0.25, true), (0.35, false), (-0.5, false)] {
        let c = [cp(1.0, y0, -1.0, 0.0), cp(-1.0, -y0, 1.0, 0.0)];
        assert_eq!(
            closes_for_all_scales(&c, Vec2::ZERO, mu),
            expect,
            "y0 = {y0}"
        );
    }
}

#[test]
fn contacts_on_one_face_never_close() {
    // Bottom face of the unit box: every force has f_y ≥ 0, so d = (0, 1, 0) is a
    // supporting half-space (with μ = ∞ the edges are tangential: boundary).
    let c = [
        cp(-0.9, -1.0, 0.0, 1.0),
        cp(-0.3, -1.0, 0.0, 1.0),
        cp(0.4, -1.0, 0.0, 1.0),
        cp(0.8, -1.0, 0.0, 1.0),
    ];
    for mu in [0.0, 0.1, 0.3, 1.0, 10.0, 1e3, f32::INFINITY] {
        for center in [Vec2::ZERO, Vec2::new(0.3, -0.2), Vec2::new(5.0, 5.0)] {
            assert!(!closes_for_all_scales(&c, center, mu), "mu = {mu}");
        }
    }
}

#[test]
fn contacts_on_two_adjacent_faces_never_close_below_unit_friction() {
    // Bottom and left faces: with μ < 1 every cone edge has f_x + f_y > 0.
    let mut rng = Rng(7);
    let h = Vec2::ONE;
    for _ in 0..500 {
        let n = 2 + rng.below(8);
        let contacts: Vec<_> = (0..n)
            .map(|i| {
                let t = rng.range(-0.98, 0.98);
                if i % 2 == 0 {
                    cp(t * h.x, -h.y, 0.0, 1.0)
                } else {
                    cp(-h.x, t * h.y, 1.0, 0.0)
                }
            })
            .collect();
        let mu = rng.range(0.0, 0.99);
        assert!(!closes_for_all_scales(&contacts, Vec2::ZERO, mu));
    }
}

#[test]
fn four_frictionless_contacts_close_a_square() {
    let c = four_frictionless_closing();
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.0));
    // Adding friction only enlarges the wrench cone.
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.3));
    // Dropping any one contact leaves three frictionless wrenches: never closure.
    for skip in 0..4 {
        let three: Vec<_> = (0..4).filter(|&i| i != skip).map(|i| c[i]).collect();
        assert!(
            !closes_for_all_scales(&three, Vec2::ZERO, 0.0),
            "skip {skip}"
        );
    }
}

#[test]
fn four_frictionless_contacts_with_one_torque_sign_do_not_close() {
    let c = four_frictionless_same_torque_sign();
    assert!(!closes_for_all_scales(&c, Vec2::ZERO, 0.0));
    // Face midpoints: all torques zero, the wrenches span only the force plane.
    let mid = [
        cp(1.0, 0.0, -1.0, 0.0),
        cp(-1.0, 0.0, 1.0, 0.0),
        cp(0.0, 1.0, 0.0, -1.0),
        cp(0.0, -1.0, 0.0, 1.0),
    ];
    assert!(!closes_for_all_scales(&mid, Vec2::ZERO, 0.0));
    // …but any friction gives the cone edges torques of both signs.
    assert!(closes_for_all_scales(&mid, Vec2::ZERO, 0.3));
}

#[test]
fn three_frictionless_contacts_never_close() {
    // Three wrenches cannot positively span R³ (that needs at least four).
    let mut rng = Rng(3);
    for _ in 0..3000 {
        let center = Vec2::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        let h = Vec2::new(rng.range(0.05, 2.0), rng.range(0.05, 2.0));
        let offset = Vec2::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)) * h;
        let c: Vec<_> = (0..3)
            .map(|_| box_contact(&mut rng, center + offset, h))
            .collect();
        assert!(!closes_for_all_scales(&c, center, 0.0), "{c:?}");
    }
    // Arbitrary points and normals too.
    for _ in 0..3000 {
        let c: Vec<_> = (0..3)
            .map(|_| {
                let a = rng.range(0.0, std::f64::consts::TAU);
                let p = Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
                ContactPoint {
                    point: p,
                    normal: Vec2::from_angle(a),
                }
            })
            .collect();
        assert!(!closes_for_all_scales(&c, Vec2::ZERO, 0.0), "{c:?}");
    }
}

#[test]
fn empty_and_single_contact_sets_do_not_close() {
    for mu in [0.0, 0.3, 10.0, f32::INFINITY] {
        assert!(!closes_for_all_scales(&[], Vec2::ZERO, mu));
        assert!(!closes_for_all_scales(
            &[cp(1.0, 0.2, -1.0, 0.0)],
            Vec2::ZERO,
            mu
        ));
        // The same contact repeated is still one contact.
        let rep = [cp(1.0, 0.2, -1.0, 0.0); 5];
        assert!(!closes_for_all_scales(&rep, Vec2::ZERO, mu));
    }
}

#[test]
fn object_squeezed_between_two_arms_and_torso_closes() {
    let center = Vec2::new(0.0, 0.48);
    let c = squeezed_disc(center, 0.1);
    assert!(closes_for_all_scales(&c, center, 0.3));
    assert!(closes_for_all_scales(&c, center, 0.05));
    // Frictionless: all normals pass through the centre, zero torques, rank 2.
    assert!(!closes_for_all_scales(&c, center, 0.0));
}

#[test]
fn degenerate_coplanar_wrenches_do_not_close() {
    // Normals through the centre along ±x only: rank 1.
    let c = [
        cp(1.0, 0.0, -1.0, 0.0),
        cp(-1.0, 0.0, 1.0, 0.0),
        cp(2.0, 0.0, -1.0, 0.0),
        cp(-3.0, 0.0, 1.0, 0.0),
    ];
    assert!(!closes_for_all_scales(&c, Vec2::ZERO, 0.0));
    // Normals along ±x at heights ±0.5: the wrenches (∓1, 0, ±0.5) positively span
    // the plane f_y = 0 but nothing pushes along y (rank 2).
    let c = [
        cp(1.0, 0.5, -1.0, 0.0),
        cp(1.0, -0.5, -1.0, 0.0),
        cp(-1.0, 0.5, 1.0, 0.0),
        cp(-1.0, -0.5, 1.0, 0.0),
    ];
    assert!(!closes_for_all_scales(&c, Vec2::ZERO, 0.0));
    // With friction the same four contacts close.
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.3));
}

#[test]
fn degenerate_normals_are_ignored() {
    let mut c = antipodal_pair();
    c.push(cp(0.0, 1.0, 0.0, 0.0));
    c.push(cp(f32::NAN, 1.0, 0.0, -1.0));
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.3));
    // Non-unit normals are re-normalised.
    let scaled: Vec<_> = four_frictionless_closing()
        .into_iter()
        .map(|c| ContactPoint {
            normal: c.normal * 3.0,
            ..c
        })
        .collect();
    assert!(closes_for_all_scales(&scaled, Vec2::ZERO, 0.0));
}

#[test]
fn invalid_torque_scale_falls_back() {
    for s in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(is_force_closure(
            &four_frictionless_closing(),
            Vec2::ZERO,
            0.0,
            s
        ));
        assert!(!is_force_closure(
            &four_frictionless_same_torque_sign(),
            Vec2::ZERO,
            0.0,
            s
        ));
    }
}

#[test]
fn contacts_beyond_the_cap_are_ignored() {
    let bottom = cp(0.0, -1.0, 0.0, 1.0);
    let mut c = vec![bottom; MAX_CLOSURE_CONTACTS];
    c.extend(four_frictionless_closing());
    assert!(!is_force_closure(&c, Vec2::ZERO, 0.0, 1.0));
    let mut c = four_frictionless_closing();
    c.extend(std::iter::repeat_n(bottom, 2 * MAX_CLOSURE_CONTACTS));
    assert!(is_force_closure(&c, Vec2::ZERO, 0.0, 1.0));
}

#[test]
fn every_contact_a_valid_scenario_can_make_is_seen() {
    // 2 arms × 4 links + the torso = 9 bodies, each touching each of 8 object parts in
    // at most 2 points: 144 contacts. The closing ones come last; none may be left out
    // (the cap used to be 64, so a many-part object's later contacts were dropped).
    let most = 144;
    assert_eq!(most, 9 * 2 * wholearm::scenario::limits::MAX_OBJECT_PARTS);
    assert!(most <= MAX_CLOSURE_CONTACTS);
    let bottom = cp(0.0, -1.0, 0.0, 1.0);
    let mut c = vec![bottom; most - 4];
    c.extend(four_frictionless_closing());
    assert!(is_force_closure(&c, Vec2::ZERO, 0.0, 1.0));
    assert_eq!(contact_wrenches(&c, Vec2::ZERO, 0.0, 1.0).dropped(), 0);
    // Past the cap, the left-out contacts are counted.
    c.extend([bottom; 7]);
    assert_eq!(
        contact_wrenches(&c, Vec2::ZERO, 0.0, 1.0).dropped(),
        c.len() - MAX_CLOSURE_CONTACTS
    );
}

#[test]
fn physics_style_duplicate_manifold_points() {
    // Two manifold points per face, plus exact repeats, as a physics engine reports.
    let mut c = Vec::new();
    for &p in &four_frictionless_closing() {
        let t = Vec2::new(-p.normal.y, p.normal.x) * 0.1;
        c.extend([
            p,
            p,
            ContactPoint {
                point: p.point + t,
                ..p
            },
        ]);
    }
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.0));
    assert!(closes_for_all_scales(&c, Vec2::ZERO, 0.3));
}

// --- Invariance ----------------------------------------------------------------------

#[test]
fn answer_is_invariant_under_rigid_motion_and_torque_scale() {
    let sq = Vec2::ZERO;
    let disc_c = Vec2::new(0.0, 0.48);
    let cases: Vec<(Vec<ContactPoint>, Vec2, f32, bool)> = vec![
        (antipodal_pair(), sq, 0.3, true),
        (antipodal_pair(), sq, 0.0, false),
        (four_frictionless_closing(), sq, 0.0, true),
        (four_frictionless_same_torque_sign(), sq, 0.0, false),
        (squeezed_disc(disc_c, 0.1), disc_c, 0.3, true),
        (squeezed_disc(disc_c, 0.1), disc_c, 0.0, false),
        (
            vec![cp(-0.5, -1.0, 0.0, 1.0), cp(0.5, -1.0, 0.0, 1.0)],
            sq,
            0.5,
            false,
        ),
    ];
    let mut rng = Rng(11);
    for (contacts, center, mu, expect) in &cases {
        assert_eq!(closes_for_all_scales(contacts, *center, *mu), *expect);
        for _ in 0..20 {
            let angle = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            let shift = Vec2::new(rng.range(-10.0, 10.0), rng.range(-10.0, 10.0));
            let (c2, center2) = moved(contacts, *center, angle, shift);
            assert_eq!(
                closes_for_all_scales(&c2, center2, *mu),
                *expect,
                "pose ({angle}, {shift}) changed the answer for {contacts:?}"
            );
        }
    }
}

#[test]
fn random_sets_are_invariant_under_rigid_motion() {
    let mut rng = Rng(5);
    let (mut yes, mut no) = (0, 0);
    for _ in 0..400 {
        let h = Vec2::new(rng.range(0.2, 1.0), rng.range(0.2, 1.0));
        let n = 2 + rng.below(6);
        let c: Vec<_> = (0..n)
            .map(|_| box_contact(&mut rng, Vec2::ZERO, h))
            .collect();
        let mu = if rng.below(3) == 0 {
            0.0
        } else {
            rng.range(0.0, 1.0)
        };
        let base = closes_for_all_scales(&c, Vec2::ZERO, mu);
        if base {
            yes += 1;
        } else {
            no += 1;
        }
        for _ in 0..3 {
            let angle = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            let shift = Vec2::new(rng.range(-5.0, 5.0), rng.range(-5.0, 5.0));
            let (c2, center2) = moved(&c, Vec2::ZERO, angle, shift);
            assert_eq!(
                closes_for_all_scales(&c2, center2, mu),
                base,
                "{c:?} mu {mu}"
            );
        }
    }
    assert!(yes > 40 && no > 40, "yes {yes} no {no}");
}

// --- Independent cross-check ---------------------------------------------------------

/// Origin strictly inside the convex hull of `ws` (points in R³), by brute force over
/// all planes through three points: every supporting plane must have the origin
/// strictly on its inner side, and at least one must exist (full-dimensional hull).
fn hull_contains_origin_strictly(ws: &[[f64; 3]]) -> bool {
    const EPS: f64 = 1e-9;
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut any = false;
    for i in 0..ws.len() {
        for j in i + 1..ws.len() {
            for k in j + 1..ws.len() {
                let (u, v) = (sub(ws[j], ws[i]), sub(ws[k], ws[i]));
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                let len = dot(n, n).sqrt();
                if len < 1e-9 {
                    continue;
                }
                let n = [n[0] / len, n[1] / len, n[2] / len];
                let off = dot(n, ws[i]);
                let above = ws.iter().all(|&w| dot(n, w) - off >= -EPS);
                let below = ws.iter().all(|&w| dot(n, w) - off <= EPS);
                match (above, below) {
                    (true, true) => return false, // flat hull
                    (true, false) if -off <= EPS => return false,
                    (false, true) if -off >= -EPS => return false,
                    (false, false) => continue,
                    _ => any = true,
                }
            }
        }
    }
    any
}

#[test]
fn agrees_with_brute_force_convex_hull() {
    let mut rng = Rng(13);
    let (mut yes, mut no) = (0, 0);
    for _ in 0..1500 {
        let h = Vec2::new(rng.range(0.2, 1.5), rng.range(0.2, 1.5));
        let center = Vec2::new(rng.range(-0.3, 0.3), rng.range(-0.3, 0.3)) * h;
        // Mostly small sets (both answers common), some up to 12 contacts.
        let n = if rng.below(5) == 0 {
            7 + rng.below(6)
        } else {
            2 + rng.below(5)
        };
        let contacts: Vec<_> = (0..n)
            .map(|_| box_contact(&mut rng, Vec2::ZERO, h))
            .collect();
        let mu = if rng.below(4) == 0 {
            0.0
        } else {
            rng.range(0.0, 1.2)
        };
        // Independent wrench construction, torque scale 1.
        let theta = (mu as f64).atan();
        let mut ws = Vec::new();
        for c in &contacts {
            let r = [
                c.point.x as f64 - center.x as f64,
                c.point.y as f64 - center.y as f64,
            ];
            for a in [theta, -theta] {
                let (s, co) = a.sin_cos();
                let f = [
                    co * c.normal.x as f64 - s * c.normal.y as f64,
                    s * c.normal.x as f64 + co * c.normal.y as f64,
                ];
                ws.push([f[0], f[1], r[0] * f[1] - r[1] * f[0]]);
            }
        }
        let expect = hull_contains_origin_strictly(&ws);
        if expect {
            yes += 1;
        } else {
            no += 1;
        }
        assert_eq!(
            closes_for_all_scales(&contacts, center, mu),
            expect,
            "{contacts:?} centre {center} mu {mu}"
        );
        // The exposed wrenches positively span exactly when closure holds.
        assert_eq!(
            contact_wrenches(&contacts, center, mu, 0.5).positively_spans(),
            expect
        );
    }
    assert!(yes > 100 && no > 100, "yes {yes} no {no}");
}

/// The T of `dual_arm_t_shape.ron` against its convex hull: wherever the robot touches
/// both at the same points (the boundary they share: the crossbar's top and ends, the
/// stem's foot), the contacts on the compound's parts give the closure verdict that the
/// same contacts on the hull give, both judged about the compound's centre of mass.
#[test]
fn closure_on_a_compound_object_agrees_with_its_convex_hull_where_the_contacts_do() {
    use rand::{RngExt, SeedableRng};
    use wholearm::closure::{is_force_closure, ContactPoint};
    use wholearm::probe::Probe;
    use wholearm::scenario::Shape;

    let compound = crate::common::load("dual_arm_t_shape.ron");
    let mut hull = compound.clone();
    hull.object.shape = Shape::Polygon {
        vertices: vec![
            [-0.05, -0.19],
            [0.05, -0.19],
            [0.15, 0.01],
            [0.15, 0.11],
            [-0.15, 0.11],
            [-0.15, 0.01],
        ],
    };
    hull.validate().expect("the hull is a valid object");
    let mut on_parts = Probe::new(&compound).unwrap();
    let mut on_hull = Probe::new(&hull).unwrap();
    let (mu, r) = (compound.physics.mu_robot, on_parts.gyration_radius());
    let points = |v: &wholearm::probe::Verdict| -> Vec<ContactPoint> {
        v.contacts
            .iter()
            .map(|c| ContactPoint {
                point: c.point.into(),
                normal: c.normal.into(),
            })
            .collect()
    };
    // States: the goal states of the base policy's grasps (in closure on the parts),
    // then random arm configurations and object poses.
    let eval = Evaluation::new(&compound)
        .rotation(0.0)
        .envs_per_world(16)
        .run(wholearm::engine::PolicyKind::Base)
        .unwrap()
        .records;
    let mut states: Vec<(Vec<f32>, [f32; 3])> = Vec::new();
    for (i, _) in eval
        .iter()
        .enumerate()
        .filter(|(_, r)| r.outcome == wholearm::components::Outcome::Goal)
        .take(12)
    {
        let replay = wholearm::replay::record_episode(
            &compound,
            &wholearm::replay::ReplayOptions {
                policy: wholearm::replay::ReplayPolicy::Base,
                start: wholearm::replay::ReplayStart::Point(i),
                rotation: None,
                seed: 0,
            },
        )
        .unwrap();
        let last = replay.frames.last().unwrap();
        states.push((last.joints.clone(), last.object));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..3000 {
        let j: Vec<f32> = (0..6).map(|_| rng.random_range(-0.3..2.3)).collect();
        let pose = [
            rng.random_range(-0.15..0.15),
            rng.random_range(0.35..0.75),
            rng.random_range(-0.5..0.5),
        ];
        states.push((j, pose));
    }
    let (mut agreeing, mut in_closure, mut differing) = (0, 0, 0);
    for (j, pose) in states {
        let (Ok(a), Ok(b)) = (on_parts.judge(&j, pose, 0), on_hull.judge(&j, pose, 0)) else {
            continue;
        };
        if a.contacts.len() < 2 {
            continue;
        }
        let (pa, pb) = (points(&a), points(&b));
        // The same contacts, in whatever order the colliders list them.
        let same = pa.len() == pb.len()
            && pa.iter().all(|x| {
                pb.iter().any(|y| {
                    (x.point - y.point).length() < 1e-3 && (x.normal - y.normal).length() < 1e-3
                })
            });
        if !same {
            differing += 1;
            continue;
        }
        let com = glam::Vec2::from(a.com);
        let closure_parts = is_force_closure(&pa, com, mu, r);
        assert_eq!(
            closure_parts, a.closure,
            "the probe judges about the compound's centre"
        );
        assert_eq!(
            closure_parts,
            is_force_closure(&pb, com, mu, r),
            "{j:?} {pose:?}"
        );
        agreeing += 1;
        in_closure += closure_parts as usize;
    }
    assert!(
        agreeing >= 20,
        "{agreeing} agreeing states of ≥ 2 contacts ({differing} differ)"
    );
    assert!(
        in_closure >= 1,
        "some agreeing states are in closure ({agreeing} agree)"
    );
}
