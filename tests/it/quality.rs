//! Hand-worked values, invariances and the closure agreement of the Ferrari–Canny ε.
//!
//! Conventions (see `wholearm::quality`): a contact with inward unit normal `n` and
//! tangent `t = (−n_y, n_x)` contributes the edge forces `f± = n ± μ t` (normal force
//! 1), with wrenches `(f_x, f_y, τ/ρ)`, `τ = (p − c) × f`, `ρ` the radius of
//! gyration; ε is the distance from the origin to the nearest facet of their hull.

use glam::Vec2;
use wholearm::closure::{contact_wrenches, is_force_closure, ContactPoint, MAX_CLOSURE_CONTACTS};
use wholearm::quality::{ferrari_canny, ferrari_canny_wrenches, grasp_wrenches, QualityError};

fn cp(px: f32, py: f32, nx: f32, ny: f32) -> ContactPoint {
    ContactPoint {
        point: Vec2::new(px, py),
        normal: Vec2::new(nx, ny),
    }
}

fn eps(contacts: &[ContactPoint], mu: f32, rho: f32) -> f64 {
    f64::from(ferrari_canny(contacts, Vec2::ZERO, mu, rho).unwrap())
}

fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} (|Δ| = {:e})",
        (got - want).abs()
    );
}

/// Antipodal pair through the centre, offset `b` along the contact faces:
/// contacts at (a, b) with n = (−1, 0) and at (−a, −b) with n = (1, 0).
fn offset_antipodal(a: f32, b: f32) -> [ContactPoint; 2] {
    [cp(a, b, -1.0, 0.0), cp(-a, -b, 1.0, 0.0)]
}

/// The hand-worked value for [`offset_antipodal`], valid for 0 ≤ b ≤ μa.
///
/// Right contact: t = (0, −1), f = (−1, −sμ), τ = a(−sμ) − b(−1) = b − sμa.
/// Left contact:  t = (0, 1),  f = (1, sμ),   τ = (−a)(sμ) + b = b − sμa.
/// With z_s = (b − sμa)/ρ the four wrenches are P_s = (−1, −sμ, z_s) and
/// Q_s = (1, sμ, z_s): two segments P₊Q₊ (height z₊, direction (1, μ, 0)) and P₋Q₋
/// (height z₋, direction (1, −μ, 0)), Δ = z₋ − z₊ = 2μa/ρ. Their hull is a
/// tetrahedron; each facet holds one segment and one end of the other.
/// * Facet P₊Q₊P₋: normal (1, μ, 0) × (P₋ − P₊) = (1, μ, 0) × (0, 2μ, Δ) = (μΔ, −Δ, 2μ),
///   value 2μz₊ on the facet and 2μz₊ + 4μΔ at Q₋, so the outward normal is the
///   negative and the distance −2μz₊/|n| = 2μ(μa − b)/ρ / √(Δ²(1 + μ²) + 4μ²).
/// * Facet P₊Q₊Q₋: the mirror image under (x, y) → (−x, −y), same distance.
/// * Facets P₋Q₋P₊ and P₋Q₋Q₊: likewise 2μ(μa + b)/ρ / (same root), farther.
///
/// Substituting Δ: ε = (μa − b) / √(a²(1 + μ²) + ρ²). At b = μa the origin is on a
/// facet (ε = 0); beyond it the pair does not close.
fn offset_antipodal_eps(a: f64, b: f64, mu: f64, rho: f64) -> f64 {
    (mu * a - b) / (a * a * (1.0 + mu * mu) + rho * rho).sqrt()
}

#[test]
fn antipodal_disc() {
    // Disc of radius R: the pair at (±R, 0) is offset_antipodal with a = R, b = 0,
    // ε = μR / √(R²(1 + μ²) + ρ²). Equivalently: the four wrenches are the vertices
    // (±1, ±μ, ±k), k = μR/ρ, with x·y·z < 0, a tetrahedron inscribed in the box whose
    // facets are ±x ± y/μ ± z/k = 1 (sign product +), at 1/√(1 + 1/μ² + 1/k²).
    // Uniform disc ρ = R/√2: ε = μ/√(μ² + 3/2) (μ = 0.5: √(1/7) = 0.37796…);
    // a ring ρ = R: ε = μ/√(μ² + 2) (μ = 0.5: 1/3).
    let r = 0.15f32;
    let c = offset_antipodal(r, 0.0);
    for mu in [0.2f64, 0.5, 1.0] {
        let disc = mu / (mu * mu + 1.5).sqrt();
        let ring = mu / (mu * mu + 2.0).sqrt();
        let rho_disc = r / std::f32::consts::SQRT_2;
        assert_close(eps(&c, mu as f32, rho_disc), disc, 1e-6, "uniform disc");
        assert_close(eps(&c, mu as f32, r), ring, 1e-6, "ring");
        let box_form = 1.0 / (1.0 + 1.0 / (mu * mu) + 0.5 / (mu * mu)).sqrt();
        assert_close(disc, box_form, 1e-12, "two derivations");
    }
    assert_close(eps(&c, 0.5, r), 1.0 / 3.0, 1e-6, "ring μ = 0.5");
    // Frictionless limit: ε ≈ μ/√1.5 → 0, and exactly 0 at μ = 0 (all torques 0: the
    // four wrenches (±1, 0, 0) are collinear, no interior).
    let rho = r / std::f32::consts::SQRT_2;
    assert_close(
        eps(&c, 1e-3, rho),
        1e-3 / (1e-6f64 + 1.5).sqrt(),
        1e-8,
        "μ → 0",
    );
    assert_eq!(eps(&c, 0.0, rho), 0.0);
}

#[test]
fn antipodal_square() {
    // Square of half-side a, uniform: ρ² = (2a)² · 2 / 12 = 2a²/3. Contacts on the
    // midpoints of two opposite sides (b = 0) and offset along them (b > 0), see
    // offset_antipodal_eps: ε = (μ − b/a) / √(5/3 + μ²).
    // μ = 0.5, b = 0: 0.5/√(23/12) = √(3/23) = 0.36116…
    let a = 0.1f32;
    let rho = a * (2.0f32 / 3.0).sqrt();
    assert_close(
        eps(&offset_antipodal(a, 0.0), 0.5, rho),
        (3.0f64 / 23.0).sqrt(),
        1e-6,
        "midpoints",
    );
    for mu in [0.3f64, 0.5, 0.8] {
        for frac in [0.0, 0.25, 0.5, 0.9] {
            let b = frac * mu * f64::from(a);
            let want = (mu - b / f64::from(a)) / (5.0 / 3.0 + mu * mu).sqrt();
            assert_close(
                want,
                offset_antipodal_eps(1.0, b / f64::from(a), mu, (2.0f64 / 3.0).sqrt()),
                1e-12,
                "formula",
            );
            let got = eps(&offset_antipodal(a, b as f32), mu as f32, rho);
            assert_close(got, want, 2e-6, &format!("μ {mu} b {b}"));
        }
        // Past b = μa the line between the contacts leaves the friction cones.
        let c = offset_antipodal(a, (1.1 * mu) as f32 * a);
        assert_eq!(eps(&c, mu as f32, rho), 0.0);
        assert!(!is_force_closure(&c, Vec2::ZERO, mu as f32, rho));
    }
}

#[test]
fn three_contacts_on_a_disc() {
    // Contacts at R·u(θᵢ), θᵢ = 0, 120°, 240°, n = −u. The torque of f = n + sμt
    // is τ = (−Rn) × (sμt) = −sμR, so the wrenches are two triangles at heights
    // z = ∓k, k = μR/ρ: s = −1 at z = +k with forces at angles (θᵢ + 180°) − α,
    // s = +1 at z = −k at (θᵢ + 180°) + α, α = atan μ, all of length c = √(1 + μ²).
    // Take μ = tan 30° = 1/√3: c = 2/√3 and the six force angles are 30°, 90°, …,
    // 330°, top (z = +k) at 30°, 150°, 270°, bottom at 90°, 210°, 330°: an antiprism.
    // Its facets: the caps z = ±k (distance k), and six sides, e.g. the top edge
    // T1 = (c√3/2, c/2, k), T2 = (−c√3/2, c/2, k) with the bottom vertex
    // B = (0, c, −k). Normal ⊥ x and ⊥ (0, c/2, −2k): n = (0, 2k, c/2), value
    // n·T1 = ck + ck/2 = 3ck/2 = n·B; the other points give −3ck/2 (T3 = (0, −c, k))
    // and −3ck/2 (bottom at 210°, 330°), so it is a facet at 3ck/√(16k² + c²). The
    // other five are its images under the grasp's D3 symmetry. So
    // ε = min(k, 3ck/√(16k² + c²)):
    // * uniform disc ρ = R/√2: k = √(2/3), both are √(2/3) (a regular octahedron);
    // * ring ρ = R: k = 1/√3 < 3ck/√(…) = √(3/5), ε = 1/√3;
    // * ρ = R/2: k = 2/√3, 3ck/√(16k² + c²) = 4/√(68/3) = √(12/17) < k.
    let r = 0.15f32;
    let contacts: Vec<ContactPoint> = [0.0f32, 120.0, 240.0]
        .iter()
        .map(|d| {
            let u = Vec2::from_angle(d.to_radians());
            ContactPoint {
                point: r * u,
                normal: -u,
            }
        })
        .collect();
    let mu = 1.0 / 3f32.sqrt();
    let cases = [
        (r / std::f32::consts::SQRT_2, (2.0f64 / 3.0).sqrt()),
        (r, 1.0 / 3f64.sqrt()),
        (r / 2.0, (12.0f64 / 17.0).sqrt()),
    ];
    for (rho, want) in cases {
        assert_close(eps(&contacts, mu, rho), want, 1e-6, &format!("ρ {rho}"));
    }
}

#[test]
fn three_contacts_on_a_square() {
    // Square of half-side a (ρ² = 2a²/3): L at (−a, 0) with n = (1, 0), and U, D at
    // (a, ±b) with n = (−1, 0). With p = μ, A = μa/ρ, B = b/ρ the wrenches are
    //   L± = (1, ±p, ∓A),  U± = (−1, ∓p, B ∓ A),  D± = (−1, ∓p, −B ∓ A):
    // a parallelogram P in the plane x = −1 (yz corners a1 = (−p, −A−B) = D₊,
    // a2 = (−p, −A+B) = U₊, a3 = (p, A+B) = U₋, a4 = (p, A−B) = D₋) and a segment S
    // in x = 1 from L₊ = (p, −A) to L₋ = (−p, A). Facets of hull(P ∪ S): P itself
    // (distance 1); one per edge of P with the end of S extreme in that edge's yz
    // normal; two holding S and the vertex of P extreme ⊥ S.
    // * Edges a1a2 (y = −p) with L₋ and a3a4 (y = p) with L₊: the planes y = ∓p,
    //   distance μ.
    // * S with a3 (⊥ S means normals (n_x, A, p); the extreme vertex maximises
    //   A·y + p·z, a3 with 2pA + pB): n = (p(2A + B)/2, A, p), value n·L₊ = n_x,
    //   distance d_S = p(2A + B)/√(p²(2A + B)² + 4A² + 4p²); S with a1 is its image
    //   under the rotation (x, y, z) → (x, −y, −z) that swaps U and D.
    // * Edge a2a3 with L₋: normal (U₋ − U₊) × (L₋ − U₊) ∝ (p(2A − B), 2A, −2p),
    //   distance p(2A + B)/√(p²(2A − B)² + 4A² + 4p²) ≥ d_S; a4a1 with L₊ by symmetry.
    // So ε = min(μ, d_S). With μ = 1/2, a = 1: A² = 3/8.
    // * b = a/4 (B = A/2, 2A + B = 5A/2): d_S² = (75/128)/(75/128 + 192/128 + 128/128)
    //   = 15/79, ε = √(15/79) = 0.43574… < 1/2.
    // * b = a/2 (B = A, 2A + B = 3A): d_S² = (27/32)/(27/32 + 48/32 + 32/32) = 27/107
    //   > 1/4, so ε = μ = 1/2 (the tangential facets are nearest).
    let a = 0.1f32;
    let rho = a * (2.0f32 / 3.0).sqrt();
    let grasp = |b: f32| {
        [
            cp(-a, 0.0, 1.0, 0.0),
            cp(a, b, -1.0, 0.0),
            cp(a, -b, -1.0, 0.0),
        ]
    };
    assert_close(
        eps(&grasp(0.25 * a), 0.5, rho),
        (15.0f64 / 79.0).sqrt(),
        1e-6,
        "b = a/4",
    );
    assert_close(eps(&grasp(0.5 * a), 0.5, rho), 0.5, 1e-6, "b = a/2");
}

/// Small deterministic PRNG (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f32 {
        (lo + (hi - lo) * self.unit()) as f32
    }

    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize
    }
}

/// A random grasp: 2–16 contacts around `centre` (sometimes only on an arc), normals
/// inward up to ±70° off radial, μ in [0, 1] (sometimes exactly 0), ρ in [0.05, 0.5].
fn random_grasp(rng: &mut Rng) -> (Vec<ContactPoint>, Vec2, f32, f32) {
    let centre = Vec2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
    let n = 2 + rng.below(15);
    let arc = if rng.below(3) == 0 {
        rng.range(1.0, 4.0)
    } else {
        std::f32::consts::TAU
    };
    let start = rng.range(0.0, 6.3);
    let contacts = (0..n)
        .map(|_| {
            let u = Vec2::from_angle(start + arc * rng.range(0.0, 1.0));
            let off = rng.range(-1.2, 1.2);
            ContactPoint {
                point: centre + rng.range(0.05, 0.3) * u,
                normal: Vec2::from_angle(off).rotate(-u),
            }
        })
        .collect();
    let mu = if rng.below(8) == 0 {
        0.0
    } else {
        rng.range(0.0, 1.0)
    };
    (contacts, centre, mu, rng.range(0.05, 0.5))
}

/// Independent reference: closure.rs's unit edge wrenches scaled to normal force 1
/// (by √(1 + μ²)), ε as the minimum over the normals ±n̂ of every plane through three
/// wrenches of the support function h(d) = max_k d · w_k (see `wholearm::quality`).
fn reference_eps(contacts: &[ContactPoint], centre: Vec2, mu: f32, rho: f32) -> f64 {
    let k = (1.0 + f64::from(mu) * f64::from(mu)).sqrt();
    let ws: Vec<[f64; 3]> = contact_wrenches(contacts, centre, mu, rho)
        .as_slice()
        .iter()
        .map(|w| [w[0] * k, w[1] * k, w[2] * k])
        .collect();
    let mut best = f64::INFINITY;
    for i in 0..ws.len() {
        for j in i + 1..ws.len() {
            for l in j + 1..ws.len() {
                let (a, b, c) = (ws[i], ws[j], ws[l]);
                let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if nn < 1e-9 {
                    continue;
                }
                let s = ws
                    .iter()
                    .map(|w| (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]) / nn);
                let (hi, lo) = s.fold((f64::MIN, f64::MAX), |(h, l), x| (h.max(x), l.min(x)));
                best = best.min(hi).min(-lo);
            }
        }
    }
    // No plane at all (fewer than three wrenches, or all collinear): no interior.
    if best.is_finite() {
        best.max(0.0)
    } else {
        0.0
    }
}

#[test]
fn agrees_with_the_closure_test_and_the_reference() {
    let mut rng = Rng(0x005E_ED0F_E951);
    let (mut closing, mut open) = (0, 0);
    for trial in 0..3000 {
        let (contacts, centre, mu, rho) = random_grasp(&mut rng);
        assert!(contacts.len() <= MAX_CLOSURE_CONTACTS);
        let e = ferrari_canny(&contacts, centre, mu, rho).unwrap();
        let closes = is_force_closure(&contacts, centre, mu, rho);
        assert_eq!(
            e > 0.0,
            closes,
            "trial {trial}: ε {e}, closure {closes}: {contacts:?} c {centre} μ {mu} ρ {rho}"
        );
        if closes {
            closing += 1;
        } else {
            open += 1;
        }
        assert!(e.is_finite() && e <= (1.0 + mu * mu).sqrt() + 1e-6);
        let want = reference_eps(&contacts, centre, mu, rho);
        assert_close(
            f64::from(e),
            want,
            1e-6,
            &format!("trial {trial} reference"),
        );
    }
    assert!(closing > 600 && open > 600, "closing {closing} open {open}");
}

#[test]
fn invariant_under_rigid_motion_and_scale() {
    let mut rng = Rng(0xACE5);
    let mut checked = 0;
    while checked < 200 {
        let (contacts, centre, mu, rho) = random_grasp(&mut rng);
        let e = ferrari_canny(&contacts, centre, mu, rho).unwrap();
        if e == 0.0 {
            continue;
        }
        checked += 1;
        let rot = Vec2::from_angle(rng.range(-3.2, 3.2));
        let shift = Vec2::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        let scale = rng.range(0.2, 5.0);
        let moved: Vec<ContactPoint> = contacts
            .iter()
            .map(|c| ContactPoint {
                point: rot.rotate(c.point - centre) * scale + centre + shift,
                normal: rot.rotate(c.normal),
            })
            .collect();
        let e2 = ferrari_canny(&moved, centre + shift, mu, rho * scale).unwrap();
        assert_close(f64::from(e2), f64::from(e), 1e-5, "rigid motion + scale");
        // Contact order and repeated contacts do not matter either.
        let mut shuffled: Vec<ContactPoint> = contacts.iter().rev().copied().collect();
        shuffled.extend_from_slice(&contacts[..1]);
        let e3 = ferrari_canny(&shuffled, centre, mu, rho).unwrap();
        assert_close(f64::from(e3), f64::from(e), 1e-6, "order and duplicates");
    }
}

#[test]
fn zero_when_not_in_closure() {
    let rho = 0.1;
    // Nothing, one contact, two contacts pushing the same way.
    assert_eq!(eps(&[], 0.5, rho), 0.0);
    assert_eq!(eps(&[cp(0.1, 0.0, -1.0, 0.0)], 0.5, rho), 0.0);
    assert_eq!(
        eps(
            &[cp(0.1, 0.05, -1.0, 0.0), cp(0.1, -0.05, -1.0, 0.0)],
            0.5,
            rho
        ),
        0.0
    );
    // A frictionless pinwheel on a square of half-side a: contacts (a, b), (−a, −b),
    // (−b, a), (b, −a) with inward side normals all have torque +b, so nothing
    // resists the opposite twist.
    let (a, b) = (0.1f32, 0.03f32);
    let pinwheel = [
        cp(a, b, -1.0, 0.0),
        cp(-a, -b, 1.0, 0.0),
        cp(-b, a, 0.0, -1.0),
        cp(b, -a, 0.0, 1.0),
    ];
    assert_eq!(eps(&pinwheel, 0.0, rho), 0.0);
    assert!(!is_force_closure(&pinwheel, Vec2::ZERO, 0.0, rho));
    // With friction the same four contacts close.
    assert!(eps(&pinwheel, 0.5, rho) > 0.0);
    // All contacts on the lower half of a disc, normals pointing up and inward by more
    // than the friction angle: nothing pulls the object down.
    let lower: Vec<ContactPoint> = (0..8)
        .map(|i| {
            let u = Vec2::from_angle(3.6 + 2.2 * i as f32 / 7.0);
            ContactPoint {
                point: 0.15 * u,
                normal: -u,
            }
        })
        .collect();
    assert_eq!(eps(&lower, 0.3, rho), 0.0);
    assert!(!is_force_closure(&lower, Vec2::ZERO, 0.3, rho));
}

#[test]
fn wrench_level_and_errors() {
    // The wrench-level function on the grasp's own wrenches gives the same value.
    let c = offset_antipodal(0.1, 0.01);
    let ws = grasp_wrenches(&c, Vec2::ZERO, 0.5, 0.08).unwrap();
    assert_eq!(ws.len(), 4);
    for w in &ws {
        // Normal component 1, tangential ±μ.
        assert!((w[0].abs() - 1.0).abs() < 1e-12 && (w[1].abs() - 0.5).abs() < 1e-12);
    }
    assert_eq!(
        ferrari_canny_wrenches(&ws).unwrap() as f32,
        ferrari_canny(&c, Vec2::ZERO, 0.5, 0.08).unwrap()
    );
    assert_eq!(grasp_wrenches(&c, Vec2::ZERO, 0.0, 0.08).unwrap().len(), 2);

    let nan = cp(f32::NAN, 0.0, 1.0, 0.0);
    let err = ferrari_canny(&[c[0], nan], Vec2::ZERO, 0.5, 0.1).unwrap_err();
    assert_eq!(err, QualityError::NonFiniteContact { index: 1 });
    assert!(err.to_string().contains("contact 1"), "{err}");
    let zero = cp(0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        ferrari_canny(&[zero], Vec2::ZERO, 0.5, 0.1),
        Err(QualityError::ZeroNormal { index: 0 })
    );
    for mu in [-0.1, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            ferrari_canny(&c, Vec2::ZERO, mu, 0.1),
            Err(QualityError::InvalidFriction(_))
        ));
    }
    for rho in [0.0, -1.0, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            ferrari_canny(&c, Vec2::ZERO, 0.5, rho),
            Err(QualityError::InvalidRadiusOfGyration(_))
        ));
    }
    assert!(matches!(
        ferrari_canny(&c, Vec2::new(f32::NAN, 0.0), 0.5, 0.1),
        Err(QualityError::NonFiniteCentre { .. })
    ));
    assert_eq!(
        ferrari_canny_wrenches(&[[1.0, 0.0, f64::NAN]]),
        Err(QualityError::NonFiniteWrench { index: 0 })
    );
}
