//! Tests of the grasping-agnostic SARSA(λ) learner.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wholearm::learner::{
    hash_tile, Divisions, Epsilon, FeatureKind, FeatureLayout, FeatureMap, LearnerError, Phi,
    Sarsa, SarsaConfig, SarsaMeta, TileCoding, TraceKind, Traces, DEFAULT_TRACE_PRUNE,
};
use wholearm::scenario::LearnerSpec;

// ---------------------------------------------------------------------------------------
// A per-thread allocation counter, to check that the hot paths do not allocate.

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> u64 {
    ALLOCS.with(|c| c.get())
}

// ---------------------------------------------------------------------------------------
// Helpers.

fn cfg(traces: TraceKind) -> SarsaConfig {
    SarsaConfig {
        traces,
        ..SarsaConfig::default()
    }
}

fn tiles(bounds: Vec<[f32; 2]>, n: usize, tilings: usize, hash: Option<usize>) -> FeatureMap {
    FeatureMap::tiles(bounds, n, tilings, hash).unwrap()
}

fn active(map: &FeatureMap, s: &[f32]) -> Vec<usize> {
    let mut phi = map.new_phi();
    map.encode(s, &mut phi);
    phi.active().unwrap().to_vec()
}

fn below(x: f32) -> f32 {
    x.next_down()
}

const ALL_TRACES: [TraceKind; 3] = [
    TraceKind::Accumulating,
    TraceKind::Replacing,
    TraceKind::TrueOnline,
];

// ---------------------------------------------------------------------------------------
// Chain walk: states 0..N on a line, actions 0 = left (stays at 0), 1 = right, reward −1
// per step, terminal at N. Q*(s, right) = −(1 − γ^(N−s))/(1 − γ).

const CHAIN: usize = 8;

fn chain_q_star(gamma: f32) -> Vec<[f32; 2]> {
    let v = |s: usize| -> f64 {
        let g = gamma as f64;
        -(0..CHAIN - s).map(|k| g.powi(k as i32)).sum::<f64>()
    };
    (0..CHAIN)
        .map(|s| {
            let left = -1.0 + gamma as f64 * v(s.saturating_sub(1));
            let right = -1.0 + gamma as f64 * if s + 1 == CHAIN { 0.0 } else { v(s + 1) };
            [left as f32, right as f32]
        })
        .collect()
}

fn chain_config(
    traces: TraceKind,
    alpha: f32,
    adaptive_step: bool,
    epsilon: Epsilon,
) -> SarsaConfig {
    SarsaConfig {
        gamma: 0.95,
        lambda: 0.9,
        alpha,
        adaptive_step,
        traces,
        epsilon,
        default_prior: 0.0,
        trace_prune: DEFAULT_TRACE_PRUNE,
    }
}

fn train_chain(config: SarsaConfig, episodes: usize, seed: u64) -> Sarsa {
    // One tile per state: state s lies in [s − 0.5, s + 0.5).
    let map = tiles(vec![[-0.5, CHAIN as f32 - 0.5]], CHAIN, 1, None);
    let mut l = Sarsa::new(config, map, 2).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tr = l.new_traces();
    let (mut phi, mut phi_next) = (l.new_phi(), l.new_phi());
    for _ in 0..episodes {
        l.start_episode(&mut tr);
        let mut s = 0usize;
        l.features().encode(&[s as f32], &mut phi);
        let mut a = l.choose(&phi, &mut rng);
        for _step in 0..200 {
            let s2 = if a == 0 { s.saturating_sub(1) } else { s + 1 };
            if s2 == CHAIN {
                l.update(&mut tr, &phi, a, -1.0, None);
                break;
            }
            l.features().encode(&[s2 as f32], &mut phi_next);
            let a2 = l.choose(&phi_next, &mut rng);
            l.update(&mut tr, &phi, a, -1.0, Some((&phi_next, a2)));
            std::mem::swap(&mut phi, &mut phi_next);
            s = s2;
            a = a2;
        }
    }
    l
}

/// Checks the greedy policy is "right" everywhere and, if `tol` is given, that
/// Q(s, right) (every state is on the greedy path from 0) is within `tol` of Q*.
fn check_chain(l: &Sarsa, tol: Option<f32>, what: &str) {
    let qs = chain_q_star(l.config().gamma);
    let mut phi = l.new_phi();
    for (s, q_star) in qs.iter().enumerate() {
        l.features().encode(&[s as f32], &mut phi);
        assert_eq!(l.greedy(&phi), 1, "{what}: greedy action at state {s}");
        if let Some(tol) = tol {
            let q = l.q(&phi, 1);
            assert!(
                (q - q_star[1]).abs() < tol,
                "{what}: Q({s}, right) = {q}, Q* = {}",
                q_star[1]
            );
        }
    }
}

#[test]
fn chain_walk_learns_optimal_policy_and_q_star() {
    // ε falls linearly to 0, so the last episodes are greedy and on-policy SARSA(λ)
    // settles on Q* along the greedy path. With α = 1 and the adaptive bound, and with a
    // small fixed α.
    let ramp = Epsilon::Linear {
        start: 0.5,
        end: 0.0,
        decisions: 1500,
    };
    for traces in ALL_TRACES {
        for seed in 0..3 {
            let l = train_chain(chain_config(traces, 1.0, true, ramp.clone()), 400, seed);
            check_chain(&l, Some(1e-3), &format!("{traces:?} adaptive, seed {seed}"));
            assert!(l.alpha() <= 1.0 && l.alpha() > 0.0);
            let l = train_chain(chain_config(traces, 0.2, false, ramp.clone()), 400, seed);
            check_chain(&l, Some(1e-3), &format!("{traces:?} α = 0.2, seed {seed}"));
            assert_eq!(l.alpha(), 0.2);
        }
    }
    // The thesis's ε = 1/t: rare late exploration can perturb Q, the policy is optimal.
    for traces in ALL_TRACES {
        let l = train_chain(chain_config(traces, 1.0, true, Epsilon::InverseT), 400, 7);
        check_chain(&l, Some(0.5), &format!("{traces:?} ε = 1/t"));
    }
}

#[test]
fn true_online_with_lambda_zero_is_one_step_sarsa() {
    let ramp = Epsilon::Constant(0.2);
    let mut a = chain_config(TraceKind::TrueOnline, 0.5, false, ramp.clone());
    a.lambda = 0.0;
    let mut b = chain_config(TraceKind::Accumulating, 0.5, false, ramp);
    b.lambda = 0.0;
    let (la, lb) = (train_chain(a, 30, 4), train_chain(b, 30, 4));
    for (x, y) in la.weights().iter().zip(lb.weights()) {
        assert!((x - y).abs() < 1e-5, "{x} vs {y}");
    }
}

/// (x, r, x′) with x, x′ in the full weight space.
type Transition = (Vec<f32>, f32, Option<Vec<f32>>);

/// Straightforward full-vector SARSA(λ) over (x, r, x′) transitions, x in the full
/// weight space; `None` x′ is terminal.
fn reference_weights(config: &SarsaConfig, len: usize, transitions: &[Transition]) -> Vec<f32> {
    let dot = |u: &[f32], v: &[f32]| u.iter().zip(v).map(|(a, b)| a * b).sum::<f32>();
    let (g, gl) = (config.gamma, config.gamma * config.lambda);
    let (mut th, mut e) = (vec![0.0f32; len], vec![0.0f32; len]);
    let (mut alpha, mut q_old) = (config.alpha, 0.0f32);
    let zero = vec![0.0f32; len];
    for (x, r, next) in transitions {
        let xn = next.as_deref().unwrap_or(&zero);
        let (q, qn) = (dot(&th, x), dot(&th, xn));
        let delta = r + g * qn - q;
        let ex = dot(&e, x);
        for i in 0..len {
            e[i] = match config.traces {
                TraceKind::Accumulating => gl * e[i] + x[i],
                TraceKind::Replacing => (gl * e[i]).max(x[i]),
                TraceKind::TrueOnline => gl * e[i] + (1.0 - alpha * gl * ex) * x[i],
            };
        }
        let d: f32 = (0..len).map(|i| e[i] * (g * xn[i] - x[i])).sum();
        if config.adaptive_step && d != 0.0 {
            alpha = alpha.min(1.0 / d.abs());
        }
        for i in 0..len {
            th[i] += match config.traces {
                TraceKind::TrueOnline => {
                    alpha * (delta + q - q_old) * e[i] - alpha * (q - q_old) * x[i]
                }
                _ => alpha * delta * e[i],
            };
        }
        q_old = qn;
        if next.is_none() {
            e.fill(0.0);
            q_old = 0.0;
        }
    }
    th
}

#[test]
fn updates_match_full_vector_reference() {
    let maps = [
        tiles(vec![[0.0, 1.0]; 2], 3, 1, None),
        tiles(vec![[0.0, 1.0]; 2], 3, 3, None),
        tiles(vec![[0.0, 1.0]; 2], 3, 4, Some(11)),
        FeatureMap::rbf(vec![[0.0, 1.0]; 2], 3).unwrap(),
    ];
    let n_actions = 3;
    for map in maps {
        for traces in ALL_TRACES {
            for adaptive in [true, false] {
                let config = SarsaConfig {
                    gamma: 0.9,
                    lambda: 0.8,
                    alpha: if adaptive { 1.0 } else { 0.05 },
                    adaptive_step: adaptive,
                    traces,
                    epsilon: Epsilon::Constant(1.0),
                    default_prior: 0.0,
                    trace_prune: DEFAULT_TRACE_PRUNE,
                };
                let mut l = Sarsa::new(config.clone(), map.clone(), n_actions).unwrap();
                let len = l.weights().len();
                let full = |phi: &Phi, a: usize| -> Vec<f32> {
                    let mut x = vec![0.0; len];
                    match phi.active() {
                        Some(act) => act.iter().for_each(|&f| x[f * n_actions + a] = 1.0),
                        None => {
                            for (f, &v) in phi.values().unwrap().iter().enumerate() {
                                x[f * n_actions + a] = v;
                            }
                        }
                    }
                    x
                };
                let mut rng = ChaCha8Rng::seed_from_u64(21);
                let mut tr = l.new_traces();
                let (mut phi, mut phi_next) = (l.new_phi(), l.new_phi());
                let mut transitions = Vec::new();
                let mut s = [0.5f32, 0.5];
                l.features().encode(&s, &mut phi);
                let mut a = rng.random_range(0..n_actions);
                for _ in 0..300 {
                    let r = rng.random_range(-1.0f32..1.0);
                    if rng.random_bool(0.1) {
                        transitions.push((full(&phi, a), r, None));
                        l.update(&mut tr, &phi, a, r, None);
                        s = [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)];
                        l.features().encode(&s, &mut phi);
                        a = rng.random_range(0..n_actions);
                        continue;
                    }
                    for x in s.iter_mut() {
                        *x = (*x + rng.random_range(-0.3f32..0.3)).clamp(0.0, 1.0);
                    }
                    l.features().encode(&s, &mut phi_next);
                    let a2 = rng.random_range(0..n_actions);
                    transitions.push((full(&phi, a), r, Some(full(&phi_next, a2))));
                    l.update(&mut tr, &phi, a, r, Some((&phi_next, a2)));
                    std::mem::swap(&mut phi, &mut phi_next);
                    a = a2;
                }
                let want = reference_weights(&config, len, &transitions);
                for (i, (&got, &want)) in l.weights().iter().zip(&want).enumerate() {
                    assert!(
                        (got - want).abs() <= 1e-3 * (1.0 + want.abs()),
                        "{:?} {traces:?} adaptive {adaptive}: w[{i}] = {got}, reference {want}",
                        map.layout()
                    );
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Tile coding.

#[test]
fn tile_edges_and_bounds() {
    let map = tiles(vec![[0.0, 1.0]], 4, 1, None);
    assert_eq!(map.num_features(), 4);
    assert_eq!(active(&map, &[0.0]), [0], "lo → tile 0");
    assert_eq!(active(&map, &[1.0]), [3], "hi → last tile");
    assert_eq!(
        active(&map, &[0.25]),
        [1],
        "at an interior edge → upper tile"
    );
    assert_eq!(active(&map, &[below(0.25)]), [0], "just below an edge");
    assert_eq!(active(&map, &[0.5]), [2]);
    assert_eq!(active(&map, &[below(0.5)]), [1]);
    assert_eq!(active(&map, &[below(1.0)]), [3]);
    assert_eq!(active(&map, &[-3.0]), [0], "below lo clamps");
    assert_eq!(active(&map, &[7.0]), [3], "above hi clamps");
    assert_eq!(active(&map, &[f32::INFINITY]), [3]);
    assert_eq!(active(&map, &[f32::NEG_INFINITY]), [0]);

    // Exact edges: n = 3 over [−1, 2], edges at 0 and 1. Inexact edges: n = 5 over
    // [−1, 1], edges at ±0.6, ±0.2. One f32 ulp decides (edges are resolved in f64,
    // relative to the span of the bounds).
    let map = tiles(vec![[-1.0, 2.0]], 3, 1, None);
    assert_eq!(active(&map, &[0.0]), [1]);
    assert_eq!(active(&map, &[-1e-7]), [0]);
    assert_eq!(active(&map, &[1.0]), [2]);
    assert_eq!(active(&map, &[below(1.0)]), [1]);
    let map = tiles(vec![[-1.0, 1.0]], 5, 1, None);
    let up = f32::next_up;
    // f32(0.2) and f32(0.6) lie just above the true edges, f32(−0.2) and f32(−0.6) just
    // below them: the tile is the one containing the f32 value.
    assert_eq!(active(&map, &[0.2]), [3]);
    assert_eq!(active(&map, &[below(0.2)]), [2]);
    assert_eq!(active(&map, &[0.6]), [4]);
    assert_eq!(active(&map, &[below(0.6)]), [3]);
    assert_eq!(active(&map, &[-0.2]), [1]);
    assert_eq!(active(&map, &[up(-0.2)]), [2]);
    assert_eq!(active(&map, &[-0.6]), [0]);
    assert_eq!(active(&map, &[up(-0.6)]), [1]);
}

#[test]
fn tile_mixed_radix_order() {
    // Dimension 0 least significant.
    let map = tiles(vec![[0.0, 3.0], [0.0, 3.0], [0.0, 3.0]], 3, 1, None);
    assert_eq!(map.num_features(), 27);
    assert_eq!(active(&map, &[2.5, 0.5, 0.5]), [2]);
    assert_eq!(active(&map, &[0.5, 2.5, 0.5]), [6]);
    assert_eq!(active(&map, &[0.5, 0.5, 2.5]), [18]);
    assert_eq!(active(&map, &[1.5, 2.5, 1.5]), [1 + 3 * 2 + 9]);
    // Per-dimension bounds are independent.
    let map = tiles(vec![[0.0, 1.0], [-10.0, 10.0]], 2, 1, None);
    assert_eq!(active(&map, &[0.75, -5.0]), [1]);
    assert_eq!(active(&map, &[0.25, 5.0]), [2]);
    let FeatureMap::Tiles(t) = &map else { panic!() };
    let mut c = [0; 2];
    t.coords(&[0.75, 5.0], 0, &mut c);
    assert_eq!(c, [1, 1]);
    assert_eq!(t.tile_index(&[0.75, 5.0], 0), 3);
}

#[test]
fn offset_tilings() {
    // 4 tilings over [0, 1], n = 4 (width 0.25): each tiling has 5 divisions, tiling k is
    // displaced by k/4 of a width (dimension 0 uses the odd number 1).
    let map = tiles(vec![[0.0, 1.0]], 4, 4, None);
    assert_eq!(map.num_features(), 4 * 5);
    assert_eq!(map.max_active(), 4);
    let tile_of = |x: f32| -> Vec<usize> {
        active(&map, &[x])
            .iter()
            .enumerate()
            .map(|(k, &i)| i - 5 * k)
            .collect()
    };
    assert_eq!(tile_of(0.0), [0, 0, 0, 0]);
    assert_eq!(
        tile_of(1.0),
        [3, 4, 4, 4],
        "hi: last tile of tiling 0, displaced ones"
    );
    assert_eq!(tile_of(-1.0), tile_of(0.0));
    assert_eq!(tile_of(2.0), tile_of(1.0));
    // Tiling k's edges lie at (j − k/4)·0.25: 0.1875 is an edge of tiling 1, 0.125 of
    // tiling 2, 0.0625 of tiling 3. Near them only that tiling changes.
    assert_eq!(tile_of(below(0.1875)), [0, 0, 1, 1]);
    assert_eq!(tile_of(0.1875), [0, 1, 1, 1]);
    assert_eq!(tile_of(0.24), [0, 1, 1, 1]);
    assert_eq!(tile_of(0.25), [1, 1, 1, 1]);
    // Two states in the same tiling-0 tile differ in the offset tilings.
    assert_eq!(tile_of(0.01)[0], tile_of(0.2)[0]);
    assert_ne!(tile_of(0.01), tile_of(0.2));
    // Multi-dimensional displacement uses the odd integers: dimension 1 moves 3/4.
    let map = tiles(vec![[0.0, 1.0], [0.0, 1.0]], 4, 4, None);
    let FeatureMap::Tiles(t) = &map else { panic!() };
    assert_eq!(t.offset(1, 1), 0.75);
    let mut c = [0; 2];
    t.coords(&[0.0, 0.0625], 1, &mut c);
    assert_eq!(
        c,
        [0, 1],
        "0.0625 = 0.25 − 0.75·0.25: an edge of tiling 1 in dim 1"
    );
    t.coords(&[0.0, below(0.0625)], 1, &mut c);
    assert_eq!(c, [0, 0]);
    // Indices are sorted, one per tiling, inside their tiling's block.
    let a = active(&map, &[0.3, 0.7]);
    assert_eq!(a.len(), 4);
    for (k, &i) in a.iter().enumerate() {
        assert!((k * 25..(k + 1) * 25).contains(&i));
    }
}

#[test]
fn hashed_tiles_stay_in_range_and_are_deterministic() {
    let m = 1000;
    let map = tiles(vec![[0.0, 1.0]; 3], 10, 8, Some(m));
    assert_eq!(map.num_features(), m);
    let FeatureMap::Tiles(t) = &map else { panic!() };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut phi = map.new_phi();
    for _ in 0..2000 {
        let s: Vec<f32> = (0..3).map(|_| rng.random_range(-0.2..1.2)).collect();
        map.encode(&s, &mut phi);
        let a = phi.active().unwrap();
        assert!(!a.is_empty() && a.len() <= 8);
        assert!(a.iter().all(|&i| i < m));
        assert!(a.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
        let mut want: Vec<usize> = (0..8)
            .map(|k| hash_tile(k, t.tile_index(&s, k), m))
            .collect();
        want.sort_unstable();
        want.dedup();
        assert_eq!(a, want.as_slice());
        // A second map built from the same layout hashes identically.
        let again = FeatureMap::from_layout(&map.layout()).unwrap();
        assert_eq!(active(&again, &s), want);
    }
    // The hash is fixed: pinned values (policy files depend on them).
    assert_eq!(hash_tile(0, 0, 1 << 20), hash_tile(0, 0, 1 << 20));
    let pinned = [hash_tile(0, 0, 1_000_003), hash_tile(3, 12345, 1_000_003)];
    assert_eq!(pinned, [PINNED_0, PINNED_1]);
}

// splitmix64(splitmix64(k) ^ index) mod 1_000_003.
const PINNED_0: usize = 518_421;
const PINNED_1: usize = 161_938;

// ---------------------------------------------------------------------------------------
// RBFs.

#[test]
fn rbf_values_and_count() {
    let map = FeatureMap::rbf(vec![[0.0, 1.0], [0.0, 2.0]], 3).unwrap();
    assert_eq!(map.num_features(), 9);
    assert!(!map.is_sparse());
    let mut phi = map.new_phi();
    // Centres (0, .5, 1) × (0, 1, 2); feature index c0 + 3·c1.
    map.encode(&[0.5, 1.0], &mut phi);
    let v = phi.values().unwrap();
    assert!((v[4] - 1.0).abs() < 1e-6, "value at its centre");
    let e = (-0.5f32).exp();
    for j in [1, 3, 5, 7] {
        assert!(
            (v[j] - e).abs() < 1e-6,
            "one spacing along one axis: {}",
            v[j]
        );
    }
    for j in [0, 2, 6, 8] {
        assert!((v[j] - e * e).abs() < 1e-6, "one spacing along both axes");
    }
    map.encode(&[0.0, 2.0], &mut phi);
    assert!((phi.values().unwrap()[6] - 1.0).abs() < 1e-6);
    // Count n^d, including the thesis's largest single-arm grid.
    let big = FeatureMap::rbf(vec![[-1.0, 1.0]; 6], 6).unwrap();
    assert_eq!(big.num_features(), 46656);
    let mut phi = big.new_phi();
    big.encode(&[0.2; 6], &mut phi);
    let v = phi.values().unwrap();
    assert_eq!(v.len(), 46656);
    assert!(v.iter().all(|&x| (0.0..=1.0).contains(&x)));
}

// ---------------------------------------------------------------------------------------
// Adaptive step size.

/// Runs a random walk with random rewards and terminations; returns the final α.
fn random_run(map: FeatureMap, traces: TraceKind, adaptive: bool, steps: usize, seed: u64) -> f32 {
    let n_actions = 5;
    let config = SarsaConfig {
        gamma: 0.99,
        lambda: 0.9,
        alpha: 1.0,
        adaptive_step: adaptive,
        traces,
        epsilon: Epsilon::Constant(0.3),
        default_prior: 0.0,
        trace_prune: DEFAULT_TRACE_PRUNE,
    };
    let d = map.dim();
    let mut l = Sarsa::new(config, map, n_actions).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tr = l.new_traces();
    let (mut phi, mut phi_next) = (l.new_phi(), l.new_phi());
    let mut state: Vec<f32> = vec![0.5; d];
    l.features().encode(&state, &mut phi);
    let mut a = l.choose(&phi, &mut rng);
    let mut prev_alpha = l.alpha();
    for _ in 0..steps {
        for x in state.iter_mut() {
            *x = (*x + rng.random_range(-0.15f32..0.15)).clamp(-0.1, 1.1);
        }
        let reward = rng.random_range(-5.0f32..5.0);
        let report = if rng.random_bool(0.05) {
            let r = l.update(&mut tr, &phi, a, reward, None);
            state
                .iter_mut()
                .for_each(|x| *x = rng.random_range(0.0..1.0));
            l.features().encode(&state, &mut phi);
            a = l.choose(&phi, &mut rng);
            r
        } else {
            l.features().encode(&state, &mut phi_next);
            let a2 = l.choose(&phi_next, &mut rng);
            let r = l.update(&mut tr, &phi, a, reward, Some((&phi_next, a2)));
            std::mem::swap(&mut phi, &mut phi_next);
            a = a2;
            r
        };
        assert_eq!(report.alpha, l.alpha());
        if adaptive {
            assert!(l.alpha() <= prev_alpha, "{traces:?}: α increased");
            assert!(
                report.step_bound.abs() <= 1.0 + 1e-5,
                "{traces:?}: |α e·(γφ′ − φ)| = {}",
                report.step_bound.abs()
            );
        } else {
            assert_eq!(l.alpha(), 1.0);
        }
        assert!(report.delta.is_finite());
        prev_alpha = l.alpha();
    }
    assert!(
        l.weights().iter().all(|w| w.is_finite()),
        "{traces:?}: weights"
    );
    l.alpha()
}

#[test]
fn adaptive_step_never_increases_and_bounds_the_step() {
    for traces in ALL_TRACES {
        random_run(
            tiles(vec![[0.0, 1.0]; 3], 4, 1, None),
            traces,
            true,
            20_000,
            1,
        );
        // With several active features the bound must bite (α ≤ 1/8 on a fresh trace).
        let a = random_run(
            tiles(vec![[0.0, 1.0]; 3], 4, 8, None),
            traces,
            true,
            20_000,
            2,
        );
        assert!(a <= 0.125, "{traces:?}: α = {a}");
        let a = random_run(
            tiles(vec![[0.0, 1.0]; 3], 6, 8, Some(97)),
            traces,
            true,
            20_000,
            3,
        );
        assert!(a <= 0.125, "{traces:?}: α = {a}");
        let rbf = FeatureMap::rbf(vec![[0.0, 1.0]; 2], 4).unwrap();
        let a = random_run(rbf, traces, true, 5_000, 4);
        assert!(a < 1.0, "{traces:?}: α = {a}");
    }
}

#[test]
fn fixed_step_stays_fixed() {
    random_run(
        tiles(vec![[0.0, 1.0]; 2], 4, 1, None),
        TraceKind::Accumulating,
        false,
        500,
        5,
    );
}

// ---------------------------------------------------------------------------------------
// Action selection.

#[test]
fn fresh_learner_is_greedy_zero_everywhere() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let maps = [
        tiles(vec![[0.0, 1.0]; 4], 3, 1, None),
        tiles(vec![[0.0, 1.0]; 4], 3, 4, Some(500)),
        FeatureMap::rbf(vec![[0.0, 1.0]; 3], 3).unwrap(),
    ];
    for map in maps {
        let l = Sarsa::new(SarsaConfig::default(), map, 27).unwrap();
        let mut phi = l.new_phi();
        for _ in 0..100 {
            let s: Vec<f32> = (0..l.features().dim())
                .map(|_| rng.random_range(-1.0..2.0))
                .collect();
            l.features().encode(&s, &mut phi);
            assert_eq!(l.greedy(&phi), 0);
        }
    }
    // Ties among equal maxima also go to the lowest index.
    let mut l = Sarsa::new(
        SarsaConfig::default(),
        tiles(vec![[0.0, 1.0]], 2, 1, None),
        40,
    )
    .unwrap();
    let mut phi = l.new_phi();
    l.features().encode(&[0.1], &mut phi);
    let (i5, i37) = (l.weight_index(0, 5), l.weight_index(0, 37));
    l.weights_mut()[i5] = 2.0;
    l.weights_mut()[i37] = 2.0;
    assert_eq!(l.greedy(&phi), 5);
    let i38 = l.weight_index(0, 38);
    l.weights_mut()[i38] = 2.5;
    assert_eq!(l.greedy(&phi), 38, "argmax beyond the first chunk of 32");
    let mut q = vec![0.0; 40];
    l.q_all(&phi, &mut q);
    assert_eq!((q[5], q[37], q[38], q[0]), (2.0, 2.0, 2.5, 0.0));
}

#[test]
fn epsilon_schedules() {
    let map = tiles(vec![[0.0, 1.0]], 2, 1, None);
    let mut rng = ChaCha8Rng::seed_from_u64(3);

    let mut l = Sarsa::new(SarsaConfig::default(), map.clone(), 4).unwrap();
    let mut phi = l.new_phi();
    l.features().encode(&[0.3], &mut phi);
    assert_eq!(l.epsilon(), 1.0, "first decision is random");
    l.choose(&phi, &mut rng);
    assert_eq!(l.decisions(), 1);
    assert_eq!(l.epsilon(), 0.5);
    l.choose(&phi, &mut rng);
    assert!((l.epsilon() - 1.0 / 3.0).abs() < 1e-7);
    assert_eq!(Epsilon::InverseT.at(1), 1.0);
    assert_eq!(Epsilon::InverseT.at(4), 0.25);

    // With ε = 1/t, a fresh learner's first choice is uniform over the actions.
    let mut counts = [0usize; 4];
    for seed in 0..400 {
        let mut l = Sarsa::new(SarsaConfig::default(), map.clone(), 4).unwrap();
        counts[l.choose(&phi, &mut ChaCha8Rng::seed_from_u64(seed))] += 1;
    }
    assert!(counts.iter().all(|&c| c > 60), "{counts:?}");

    let c = Epsilon::Constant(0.2);
    assert_eq!((c.at(1), c.at(1_000_000)), (0.2, 0.2));
    let lin = Epsilon::Linear {
        start: 1.0,
        end: 0.1,
        decisions: 11,
    };
    assert_eq!(lin.at(1), 1.0);
    assert!((lin.at(6) - 0.55).abs() < 1e-6);
    assert!((lin.at(11) - 0.1).abs() < 1e-7);
    assert!((lin.at(1000) - 0.1).abs() < 1e-7);

    // ε = 0: always greedy; ε = 1: never stuck on the greedy action.
    let config = SarsaConfig {
        epsilon: Epsilon::Constant(0.0),
        ..SarsaConfig::default()
    };
    let mut l = Sarsa::new(config, map.clone(), 4).unwrap();
    assert!((0..100).all(|_| l.choose(&phi, &mut rng) == 0));
    assert_eq!(l.epsilon(), 0.0);
    let config = SarsaConfig {
        epsilon: Epsilon::Constant(1.0),
        ..SarsaConfig::default()
    };
    let mut l = Sarsa::new(config, map, 4).unwrap();
    assert!((0..100).any(|_| l.choose(&phi, &mut rng) != 0));
}

// ---------------------------------------------------------------------------------------
// Memory and allocation.

#[test]
fn dual_arm_grid_fits_and_updates() {
    let map = tiles(vec![[-1.0, 1.0]; 9], 5, 1, None);
    assert_eq!(map.num_features(), 1_953_125);
    let mut l = Sarsa::new(SarsaConfig::default(), map, 27).unwrap();
    assert_eq!(l.weights().len(), 27 * 1_953_125);
    let mut tr = l.new_traces();
    let (mut phi, mut phi_next) = (l.new_phi(), l.new_phi());
    l.features().encode(&[0.9; 9], &mut phi);
    l.features().encode(&[-0.9; 9], &mut phi_next);
    let f = phi.active().unwrap()[0];
    assert_eq!(f, 1_953_124, "last tile of the grid");
    let rep = l.update(&mut tr, &phi, 26, -1.0, Some((&phi_next, 3)));
    assert_eq!(rep.delta, -1.0);
    assert_eq!(l.weights()[l.weight_index(f, 26)], -1.0);
    assert_eq!(l.q(&phi, 26), -1.0);
    assert_eq!(l.greedy(&phi), 0);
    l.update(&mut tr, &phi_next, 3, 10.0, None);
    assert!(l.q(&phi_next, 3) > 0.0);
}

#[test]
fn thesis_rbf_grid_updates() {
    let map = FeatureMap::rbf(vec![[-1.0, 1.0]; 6], 6).unwrap();
    let mut l = Sarsa::new(SarsaConfig::default(), map, 27).unwrap();
    let mut tr = l.new_traces();
    let (mut phi, mut phi_next) = (l.new_phi(), l.new_phi());
    l.features().encode(&[0.1; 6], &mut phi);
    l.features().encode(&[0.15; 6], &mut phi_next);
    let rep = l.update(&mut tr, &phi, 2, -1.0, Some((&phi_next, 2)));
    assert!(rep.step_bound.abs() <= 1.0 + 1e-5);
    assert!(l.q(&phi, 2) < 0.0);
    assert!(l.alpha() < 1.0);
}

#[test]
fn hot_paths_do_not_allocate() {
    let maps = [
        tiles(vec![[0.0, 1.0]; 4], 5, 1, None),
        tiles(vec![[0.0, 1.0]; 4], 5, 8, Some(4096)),
        FeatureMap::rbf(vec![[0.0, 1.0]; 3], 4).unwrap(),
    ];
    for map in maps {
        for traces in ALL_TRACES {
            let mut l = Sarsa::new(cfg(traces), map.clone(), 27).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let mut tr = l.new_traces();
            let (mut phi, mut phi_next): (Phi, Phi) = (l.new_phi(), l.new_phi());
            let mut q = vec![0.0; 27];
            let states: Vec<Vec<f32>> = (0..64)
                .map(|_| (0..map.dim()).map(|_| rng.random_range(0.0..1.0)).collect())
                .collect();
            let before = allocs();
            l.features().encode(&states[0], &mut phi);
            let mut a = l.choose(&phi, &mut rng);
            for i in 1..2000 {
                l.features().encode(&states[i % 64], &mut phi_next);
                let a2 = l.choose(&phi_next, &mut rng);
                l.q_all(&phi_next, &mut q);
                let next = if i % 50 == 0 {
                    None
                } else {
                    Some((&phi_next, a2))
                };
                l.update(&mut tr, &phi, a, -1.0, next);
                if i % 70 == 0 {
                    l.start_episode(&mut tr);
                }
                std::mem::swap(&mut phi, &mut phi_next);
                a = a2;
            }
            assert_eq!(allocs(), before, "{:?} {traces:?}", map.kind());
        }
    }
}

// ---------------------------------------------------------------------------------------
// Description and persistence surface.

#[test]
fn layout_and_meta_round_trip() {
    let map = tiles(vec![[0.0, 1.0], [-2.0, 3.5]], 4, 3, Some(777));
    let layout = map.layout();
    assert_eq!(
        layout,
        FeatureLayout {
            kind: FeatureKind::Tiles,
            n: Divisions::Uniform(4),
            tilings: 3,
            hash_size: Some(777),
            origin: None,
            bounds: vec![[0.0, 1.0], [-2.0, 3.5]],
        }
    );
    assert_eq!(FeatureMap::from_layout(&layout).unwrap(), map);
    let text = ron::to_string(&map).unwrap();
    assert_eq!(ron::from_str::<FeatureMap>(&text).unwrap(), map);
    let rbf = FeatureMap::rbf(vec![[0.0, 1.0]; 2], 3).unwrap();
    assert_eq!(FeatureMap::from_layout(&rbf.layout()).unwrap(), rbf);
    let bad = FeatureLayout {
        tilings: 2,
        ..rbf.layout()
    };
    assert_eq!(FeatureMap::from_layout(&bad), Err(LearnerError::RbfOptions));

    // Train a little, save meta + weights, rebuild, compare.
    let config = chain_config(TraceKind::Replacing, 1.0, true, Epsilon::InverseT);
    let l = train_chain(config, 20, 2);
    let meta = l.meta();
    let text = ron::to_string(&meta).unwrap();
    let meta2: SarsaMeta = ron::from_str(&text).unwrap();
    assert_eq!(meta2, meta);
    let l2 = Sarsa::from_parts(meta2, l.weights().to_vec()).unwrap();
    assert_eq!(l2.weights(), l.weights());
    assert_eq!((l2.alpha(), l2.decisions()), (l.alpha(), l.decisions()));
    assert_eq!(l2.config(), l.config());
    assert_eq!(l2.epsilon(), l.epsilon());
    assert!(matches!(
        Sarsa::from_parts(l.meta(), vec![0.0; 3]),
        Err(LearnerError::WeightLength { .. })
    ));
}

#[test]
fn constructors_reject_bad_input() {
    assert!(FeatureMap::tiles(vec![], 3, 1, None).is_err());
    assert!(FeatureMap::tiles(vec![[1.0, 1.0]], 3, 1, None).is_err());
    assert!(FeatureMap::tiles(vec![[0.0, f32::NAN]], 3, 1, None).is_err());
    assert!(FeatureMap::tiles(vec![[0.0, 1.0]], 0, 1, None).is_err());
    assert!(FeatureMap::tiles(vec![[0.0, 1.0]], 3, 0, None).is_err());
    assert!(FeatureMap::tiles(vec![[0.0, 1.0]], 3, 1, Some(0)).is_err());
    assert!(matches!(
        FeatureMap::tiles(vec![[0.0, 1.0]; 40], 10, 1, None),
        Err(LearnerError::TooLarge(_))
    ));
    // Hashing makes a huge grid usable.
    assert!(FeatureMap::tiles(vec![[0.0, 1.0]; 15], 10, 4, Some(1 << 16)).is_ok());
    let map = tiles(vec![[0.0, 1.0]], 2, 1, None);
    assert!(Sarsa::new(SarsaConfig::default(), map.clone(), 0).is_err());
    let bad = SarsaConfig {
        gamma: 1.5,
        ..SarsaConfig::default()
    };
    assert!(Sarsa::new(bad, map.clone(), 2).is_err());
    let bad = SarsaConfig {
        alpha: 0.0,
        ..SarsaConfig::default()
    };
    assert!(Sarsa::new(bad, map, 2).is_err());
}

/// A default-action prior κ is the same learner as plain SARSA(λ) whose weights for
/// every action but 0 start at −κ / tilings (tile coding: one active tile per tiling),
/// update for update; and an untrained learner with a prior keeps action 0 until its
/// value falls κ below the others'.
#[test]
fn default_prior_equals_pessimistic_initial_weights() {
    let (tilings, kappa) = (4, 5.0f32);
    let map = tiles(vec![[0.0, 1.0], [0.0, 1.0]], 3, tilings, None);
    for traces in [
        TraceKind::Accumulating,
        TraceKind::Replacing,
        TraceKind::TrueOnline,
    ] {
        let config = cfg(traces);
        let mut prior =
            Sarsa::new(config.clone().with_default_prior(kappa), map.clone(), 4).unwrap();
        let mut plain = Sarsa::new(config, map.clone(), 4).unwrap();
        let na = plain.n_actions();
        for (i, w) in plain.weights_mut().iter_mut().enumerate() {
            if i % na != 0 {
                *w = -kappa / tilings as f32;
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut tp, mut tq) = (prior.new_traces(), plain.new_traces());
        let (mut phi, mut phi2) = (map.new_phi(), map.new_phi());
        let mut q = vec![0.0; na];
        let mut q2 = vec![0.0; na];
        for episode in 0..40 {
            prior.start_episode(&mut tp);
            plain.start_episode(&mut tq);
            let mut s = [rng.random::<f32>(), rng.random::<f32>()];
            map.encode(&s, &mut phi);
            let mut a = rng.random_range(0..na);
            for step in 0..12 {
                let s2 = [rng.random::<f32>(), rng.random::<f32>()];
                map.encode(&s2, &mut phi2);
                let r = -(s2[0] + a as f32);
                let end = step == 11;
                let a2 = rng.random_range(0..na);
                let next = (!end).then_some((&phi2, a2));
                prior.update(&mut tp, &phi, a, r, next);
                plain.update(&mut tq, &phi, a, r, next);
                prior.q_all(&phi2, &mut q);
                plain.q_all(&phi2, &mut q2);
                for (x, y) in q.iter().zip(&q2) {
                    assert!(
                        (x - y).abs() < 1e-4,
                        "{traces:?} episode {episode}: {q:?} vs {q2:?}"
                    );
                }
                assert_eq!(prior.greedy(&phi2), plain.greedy(&phi2));
                s = s2;
                a = a2;
                std::mem::swap(&mut phi, &mut phi2);
            }
            let _ = s;
        }
    }
    // Untrained: action 0 is greedy and κ ahead of the rest.
    let l = Sarsa::new(
        SarsaConfig::default().with_default_prior(kappa),
        map.clone(),
        4,
    )
    .unwrap();
    let mut phi = map.new_phi();
    map.encode(&[0.5, 0.5], &mut phi);
    assert_eq!(l.greedy(&phi), 0);
    assert_eq!(l.q(&phi, 0), 0.0);
    assert_eq!(l.q(&phi, 3), -kappa);
    // A negative prior is refused.
    assert!(Sarsa::new(SarsaConfig::default().with_default_prior(-1.0), map, 4).is_err());
}

// ---------------------------------------------------------------------------------------
// Learner API for a problem of one's own: grids, pruning, names, exploration, sizes.

#[test]
fn per_dimension_n_and_an_origin_shape_the_grid() {
    // n = 2 over [0, 1] and n = 4 over [−1, 1]: 8 tiles, dimension 0 least significant.
    let layout = FeatureLayout {
        kind: FeatureKind::Tiles,
        n: Divisions::PerDim(vec![2, 4]),
        tilings: 1,
        hash_size: None,
        origin: None,
        bounds: vec![[0.0, 1.0], [-1.0, 1.0]],
    };
    assert_eq!(layout.num_features(), Ok(8));
    let map = FeatureMap::from_layout(&layout).unwrap();
    assert_eq!(map.num_features(), 8);
    assert_eq!(active(&map, &[below(0.5), -1.0]), [0]);
    assert_eq!(active(&map, &[0.5, -1.0]), [1]);
    assert_eq!(active(&map, &[0.5, -1e-7]), [1 + 2]);
    assert_eq!(active(&map, &[0.5, 0.0]), [1 + 2 * 2]);
    assert_eq!(active(&map, &[1.0, 1.0]), [1 + 2 * 3]);
    // The layout survives a round trip through text, the per-dimension list included.
    let text = ron::to_string(&layout).unwrap();
    assert!(text.contains("n:[2,4]"), "{text}");
    assert_eq!(ron::from_str::<FeatureLayout>(&text).unwrap(), layout);
    assert_eq!(map.layout(), layout);

    // Mountain-Car position: 8 tiles over [−1.2, 0.5] with a boundary at 0 (tiles3's
    // anchoring) rather than at −1.2. Width 1.7/8 = 0.2125; −1.2 lies in the tile
    // [−6·w, −5·w), so x = 0 starts the 7th tile and there are 9 in all.
    let anchored = |origin: Option<Vec<f32>>| {
        FeatureMap::from_layout(&FeatureLayout {
            kind: FeatureKind::Tiles,
            n: Divisions::Uniform(8),
            tilings: 1,
            hash_size: None,
            origin,
            bounds: vec![[-1.2, 0.5]],
        })
        .unwrap()
    };
    let at_zero = anchored(Some(vec![0.0]));
    let at_lo = anchored(None);
    assert_eq!(at_zero.num_features(), 9);
    assert_eq!(at_lo.num_features(), 8);
    assert_eq!(active(&at_zero, &[0.0]), [6]);
    assert_eq!(active(&at_zero, &[below(0.0)]), [5]);
    assert_eq!(active(&at_zero, &[-1.2]), [0]);
    assert_eq!(active(&at_zero, &[0.5]), [8]);
    assert_eq!(
        active(&at_lo, &[0.0]),
        [5],
        "anchored at −1.2: 1.2/0.2125 = 5.6"
    );
    // An origin at the lower bound is the default grid.
    let explicit = anchored(Some(vec![-1.2]));
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..1000 {
        let x = rng.random_range(-1.3f32..0.6);
        assert_eq!(active(&explicit, &[x]), active(&at_lo, &[x]), "x = {x}");
    }
    // Lists of the wrong length, and a non-finite origin, are refused.
    for (n, origin) in [
        (Divisions::PerDim(vec![2]), None),
        (Divisions::PerDim(vec![2, 0]), None),
        (Divisions::Uniform(2), Some(vec![0.0])),
        (Divisions::Uniform(2), Some(vec![0.0, f32::NAN])),
    ] {
        let bad = FeatureLayout {
            n,
            origin,
            ..layout.clone()
        };
        assert!(FeatureMap::from_layout(&bad).is_err(), "{bad:?}");
        assert!(bad.num_features().is_err(), "{bad:?}");
    }
    // RBFs take one n and no origin.
    let rbf = FeatureMap::rbf(vec![[0.0, 1.0]; 2], 3).unwrap().layout();
    for bad in [
        FeatureLayout {
            n: Divisions::PerDim(vec![3, 3]),
            ..rbf.clone()
        },
        FeatureLayout {
            origin: Some(vec![0.0, 0.0]),
            ..rbf.clone()
        },
    ] {
        assert_eq!(FeatureMap::from_layout(&bad), Err(LearnerError::RbfOptions));
    }
}

/// Sutton's tile coder (tiles3: `tiles(iht, T, floats)`): tiling k's coordinate in
/// dimension i is ⌊(⌊T·f_i⌋ + k·(2i+1)) / T⌋ for f in tile units from 0.
fn tiles3_coords(floats: &[f64], tilings: usize, k: usize) -> Vec<i64> {
    let t = tilings as i64;
    let mut b = k as i64;
    floats
        .iter()
        .map(|&f| {
            let q = (f * t as f64).floor() as i64;
            let c = (q + b).div_euclid(t);
            b += 2 * k as i64;
            c
        })
        .collect()
}

#[test]
fn an_origin_at_zero_gives_suttons_tiles() {
    // Same partition as tiles3 over the Mountain-Car box: for every tiling and
    // dimension our coordinate minus tiles3's is one constant.
    let bounds = vec![[-1.2f32, 0.5], [-0.07, 0.07]];
    let map = TileCoding::with_grid(
        bounds.clone(),
        Divisions::Uniform(8),
        Some(vec![0.0, 0.0]),
        8,
        None,
    )
    .unwrap();
    assert_eq!((map.divisions(0), map.divisions(1)), (10, 9));
    let scale: Vec<f64> = bounds
        .iter()
        .map(|&[lo, hi]| 8.0 / (hi as f64 - lo as f64))
        .collect();
    let mut shift = vec![None; 16];
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut c = [0; 2];
    for _ in 0..20_000 {
        let s = [
            rng.random_range(-1.2f32..0.5),
            rng.random_range(-0.07f32..0.07),
        ];
        let floats = [s[0] as f64 * scale[0], s[1] as f64 * scale[1]];
        for k in 0..8 {
            map.coords(&s, k, &mut c);
            let theirs = tiles3_coords(&floats, 8, k);
            for i in 0..2 {
                let d = c[i] as i64 - theirs[i];
                assert_eq!(
                    *shift[k * 2 + i].get_or_insert(d),
                    d,
                    "tiling {k} dim {i} at {s:?}"
                );
            }
        }
    }
}

#[test]
fn trace_pruning_is_a_setting() {
    // γλ = 0.5: an entry left behind falls below 1e-4 after 14 decays. With the default
    // it is dropped; with 0 it stays (and only exact zeros would go).
    let run = |prune: f32| {
        let config = SarsaConfig {
            gamma: 1.0,
            lambda: 0.5,
            ..SarsaConfig::default()
        }
        .with_trace_prune(prune);
        let map = tiles(vec![[0.0, 100.0]], 100, 1, None);
        let mut l = Sarsa::new(config, map, 1).unwrap();
        let mut tr = l.new_traces();
        let (mut p, mut pn) = (l.new_phi(), l.new_phi());
        for s in 0..20 {
            l.features().encode(&[s as f32 + 0.5], &mut p);
            l.features().encode(&[s as f32 + 1.5], &mut pn);
            l.update(&mut tr, &p, 0, 0.0, Some((&pn, 0)));
        }
        (tr.len(), tr.get(l.weight_index(0, 0)))
    };
    let (len, first) = run(DEFAULT_TRACE_PRUNE);
    assert_eq!((len, first), (14, 0.0), "entries below 1e-4 dropped");
    let (len, first) = run(0.0);
    assert_eq!(len, 20);
    assert_eq!(first, 0.5f32.powi(19));
    assert_eq!(SarsaConfig::default().trace_prune, 1e-4);
    for bad in [-1e-6, f32::NAN, f32::INFINITY] {
        let config = SarsaConfig::default().with_trace_prune(bad);
        assert!(
            matches!(
                config.validate(),
                Err(LearnerError::BadParameter {
                    field: "trace_prune",
                    ..
                })
            ),
            "{bad}"
        );
    }
}

#[test]
fn true_online_is_the_name_and_dutch_still_reads() {
    assert_eq!(
        ron::to_string(&TraceKind::TrueOnline).unwrap(),
        "TrueOnline"
    );
    assert_eq!(
        ron::from_str::<TraceKind>("Dutch").unwrap(),
        TraceKind::TrueOnline
    );
    assert_eq!(
        ron::from_str::<TraceKind>("TrueOnline").unwrap(),
        TraceKind::TrueOnline
    );
    assert_eq!(
        serde_json::from_str::<TraceKind>("\"Dutch\"").unwrap(),
        TraceKind::TrueOnline
    );
    // A policy file's learner header from before the rename.
    let old = r#"{"config":{"gamma":0.99,"lambda":0.9,"alpha":1.0,"adaptive_step":true,
        "traces":"Dutch","epsilon":"InverseT","default_prior":5.0},
        "features":{"kind":"Tiles","n":4,"tilings":4,"hash_size":null,
        "bounds":[[0.0,1.0],[0.0,1.0]]},"n_actions":3,"alpha":0.25,"decisions":7}"#;
    let meta: SarsaMeta = serde_json::from_str(old).unwrap();
    assert_eq!(meta.config.traces, TraceKind::TrueOnline);
    assert_eq!(meta.config.trace_prune, DEFAULT_TRACE_PRUNE);
    let l = Sarsa::from_parts(meta.clone(), vec![0.0; 2 * 25 * 3 * 2]).unwrap();
    // Written again, the header says TrueOnline and nothing else changes.
    let again = serde_json::to_string(&l.meta()).unwrap();
    let compact: String = old.split_whitespace().collect();
    assert_eq!(again, compact.replace("Dutch", "TrueOnline"));
    // A scenario's learner section.
    let spec: LearnerSpec = ron::from_str("(traces: Dutch)").unwrap();
    assert_eq!(spec.traces, TraceKind::TrueOnline);
}

#[test]
fn choose_at_epsilon_zero_draws_nothing() {
    let map = tiles(vec![[0.0, 1.0]], 2, 1, None);
    let config = SarsaConfig {
        epsilon: Epsilon::Linear {
            start: 0.0,
            end: 0.0,
            decisions: 5,
        },
        ..SarsaConfig::default()
    };
    let mut l = Sarsa::new(config, map.clone(), 4).unwrap();
    let mut phi = l.new_phi();
    l.features().encode(&[0.3], &mut phi);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let untouched = rng.clone();
    for _ in 0..50 {
        assert_eq!(l.choose(&phi, &mut rng), 0);
    }
    assert_eq!(l.decisions(), 50);
    assert_eq!(rng, untouched, "no random number drawn at ε = 0");
    // At ε > 0 it draws.
    let mut l = Sarsa::new(SarsaConfig::default(), map, 4).unwrap();
    l.choose(&phi, &mut rng);
    assert_ne!(rng, untouched);
}

#[test]
fn set_alpha_refuses_what_the_config_refuses() {
    let mut l = Sarsa::new(
        SarsaConfig::default(),
        tiles(vec![[0.0, 1.0]], 2, 1, None),
        2,
    )
    .unwrap();
    for bad in [0.0, -0.5, f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert!(
            matches!(
                l.set_alpha(bad),
                Err(LearnerError::BadParameter { field: "alpha", .. })
            ),
            "{bad}"
        );
        assert_eq!(l.alpha(), 1.0, "unchanged after {bad}");
    }
    assert_eq!(l.set_alpha(0.125), Ok(()));
    assert_eq!(l.alpha(), 0.125);
}

#[test]
fn huge_sizes_are_errors_not_aborts() {
    let b9 = || vec![[0.0f32, 1.0]; 9];
    // tilings × d overflows, or its table cannot be allocated: an error, at once.
    for tilings in [1usize << 62, usize::MAX / 9 + 1, usize::MAX / 9] {
        for hash in [None, Some(1 << 16)] {
            assert!(
                matches!(
                    FeatureMap::tiles(b9(), 4, tilings, hash),
                    Err(LearnerError::TooLarge(_))
                ),
                "tilings {tilings}, hash {hash:?}"
            );
        }
    }
    // Counting never allocates the table, so it answers for any size.
    let layout = |tilings, hash_size| FeatureLayout {
        kind: FeatureKind::Tiles,
        n: Divisions::Uniform(4),
        tilings,
        hash_size,
        origin: None,
        bounds: b9(),
    };
    assert_eq!(layout(1 << 40, Some(1000)).num_features(), Ok(1000));
    assert!(matches!(
        layout(1 << 50, None).num_features(),
        Err(LearnerError::TooLarge(_))
    ));
    assert_eq!(layout(4, None).num_features(), Ok(4 * 5usize.pow(9)));
    assert_eq!(layout(1, None).num_features(), Ok(4usize.pow(9)));
    // A weight table beyond isize::MAX bytes: an error before allocating.
    let map = tiles(vec![[0.0, 1.0]], 2, 1, Some(1 << 62));
    assert!(matches!(
        Sarsa::new(SarsaConfig::default(), map, 1),
        Err(LearnerError::TooLarge(_))
    ));
    let map = tiles(vec![[0.0, 1.0]], 2, 1, Some(usize::MAX));
    assert!(matches!(
        Sarsa::new(SarsaConfig::default(), map, 27),
        Err(LearnerError::TooLarge(_))
    ));
    // RBFs: n^d beyond usize, or beyond an allocation.
    assert!(matches!(
        FeatureMap::rbf(vec![[0.0, 1.0]; 9], 1 << 8),
        Err(LearnerError::TooLarge(_))
    ));
    assert!(matches!(
        FeatureMap::rbf(vec![[0.0, 1.0]; 2], 1 << 31),
        Err(LearnerError::TooLarge(_))
    ));
    let rbf = FeatureMap::rbf(vec![[0.0, 1.0]; 9], 100).unwrap();
    assert_eq!(rbf.num_features(), 100usize.pow(9));
    assert!(matches!(
        Sarsa::new(SarsaConfig::default(), rbf, 27),
        Err(LearnerError::TooLarge(_))
    ));
}

#[test]
fn layout_counts_match_the_built_maps() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for _ in 0..300 {
        let d = rng.random_range(1..5);
        let bounds: Vec<[f32; 2]> = (0..d)
            .map(|_| {
                let lo = rng.random_range(-3.0f32..1.0);
                [lo, lo + rng.random_range(0.1f32..4.0)]
            })
            .collect();
        let n = if rng.random_bool(0.5) {
            Divisions::Uniform(rng.random_range(1..7))
        } else {
            Divisions::PerDim((0..d).map(|_| rng.random_range(1..7)).collect())
        };
        let origin = rng
            .random_bool(0.5)
            .then(|| (0..d).map(|_| rng.random_range(-5.0f32..5.0)).collect());
        let layout = FeatureLayout {
            kind: FeatureKind::Tiles,
            n,
            tilings: rng.random_range(1..12),
            hash_size: rng.random_bool(0.2).then_some(97),
            origin,
            bounds,
        };
        let map = FeatureMap::from_layout(&layout).unwrap();
        assert_eq!(layout.num_features(), Ok(map.num_features()), "{layout:?}");
        // Every state of the box (and beyond it) lands on a feature in range, one per
        // tiling, in its tiling's block.
        let FeatureMap::Tiles(t) = &map else { panic!() };
        let mut phi = map.new_phi();
        let mut c = vec![0; d];
        for _ in 0..50 {
            let s: Vec<f32> = layout
                .bounds
                .iter()
                .map(|&[lo, hi]| rng.random_range(lo - 0.5..hi + 0.5))
                .collect();
            map.encode(&s, &mut phi);
            assert!(phi
                .active()
                .unwrap()
                .iter()
                .all(|&f| f < map.num_features()));
            for k in 0..t.tilings() {
                t.coords(&s, k, &mut c);
                for (i, &ci) in c.iter().enumerate() {
                    assert!(ci < t.divisions(i), "{layout:?} at {s:?}");
                }
            }
        }
    }
    let rbf = FeatureMap::rbf(vec![[0.0, 1.0]; 3], 5).unwrap();
    assert_eq!(rbf.layout().num_features(), Ok(125));
}

#[test]
fn one_type_for_the_hyper_parameters() {
    // The scenario's learner section holds a SarsaConfig and writes its fields flat.
    let config = SarsaConfig {
        gamma: 0.5,
        lambda: 0.25,
        alpha: 0.125,
        adaptive_step: false,
        traces: TraceKind::Replacing,
        epsilon: Epsilon::Linear {
            start: 0.5,
            end: 0.0,
            decisions: 10,
        },
        default_prior: 2.0,
        trace_prune: 0.0,
    };
    let spec = LearnerSpec {
        tiles: 3,
        sarsa: config.clone(),
        ..LearnerSpec::default()
    };
    let text = ron::to_string(&spec).unwrap();
    assert!(
        text.starts_with("(features:Tiles,tiles:3,tilings:4,hash_size:None,gamma:0.5,"),
        "{text}"
    );
    assert!(text.contains("trace_prune:0.0"), "{text}");
    assert_eq!(ron::from_str::<LearnerSpec>(&text).unwrap(), spec);
    assert_eq!(spec.gamma, 0.5, "the spec reads as its SarsaConfig");
    // Its field list is the derived one.
    let derived = serde_json::to_value(&config).unwrap();
    let keys: Vec<&str> = derived
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    let mut fields = SarsaConfig::FIELDS.to_vec();
    fields.sort_unstable();
    let mut keys = keys;
    keys.sort_unstable();
    assert_eq!(keys, fields);
    // Defaults: SarsaConfig's, except the prior of 5; the default pruning is not written.
    let d = LearnerSpec::default();
    assert_eq!(d.sarsa, SarsaConfig::default().with_default_prior(5.0));
    assert_eq!(ron::from_str::<LearnerSpec>("()").unwrap(), d);
    assert!(!ron::to_string(&d).unwrap().contains("trace_prune"));
    // Unknown and repeated fields are refused, naming them.
    let err = ron::from_str::<LearnerSpec>("(gama: 0.5)")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gama"), "{err}");
    let err = ron::from_str::<LearnerSpec>("(gamma: 0.5, gamma: 0.6)")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gamma"), "{err}");
    // The layout it gives, and its size without building it.
    let bounds = vec![[0.0, 1.0]; 3];
    assert_eq!(spec.num_features(&bounds), Ok(4 * 4usize.pow(3)));
    let rbf = LearnerSpec {
        features: FeatureKind::Rbf,
        ..spec
    };
    assert_eq!(rbf.num_features(&bounds), Ok(27));
}

// ---------------------------------------------------------------------------------------
// Oracle: Sutton & Barto (2018), Mountain Car (Example 10.1) with tile coding, 8 tilings
// of 8 × 8 tiles per unit box (tiles3: `tiles(iht, 8, [8x/1.7, 8ẋ/0.14])`, one weight
// vector per action), weights 0, γ = 1, ε = 0, Sarsa(λ) with replacing traces and a
// fixed α (Fig. 12.10 plots steps per episode over the first 50 episodes, 100 runs).

const MC_X: [f32; 2] = [-1.2, 0.5];
const MC_V: [f32; 2] = [-0.07, 0.07];

/// One Mountain-Car step (the book's dynamics, in f64): throttle −1, 0 or +1.
fn mc_step(x: f64, v: f64, throttle: f64) -> (f64, f64) {
    let v = (v + 0.001 * throttle - 0.0025 * (3.0 * x).cos()).clamp(-0.07, 0.07);
    let x = (x + v).clamp(-1.2, 0.5);
    (x, if x == -1.2 { 0.0 } else { v })
}

/// A Mountain-Car agent: told each state, returns an action and learns.
trait McAgent {
    /// First action of an episode from `s`.
    fn start(&mut self, rng: &mut ChaCha8Rng, s: [f32; 2]) -> usize;
    /// After reward −1: the next state (`None`: the goal), the next action.
    fn step(&mut self, rng: &mut ChaCha8Rng, s: Option<[f32; 2]>) -> usize;
}

/// Episode lengths (steps to the goal) of `episodes` episodes, all randomness from `rng`
/// (each start x ~ U[−0.6, −0.4), v = 0); actions 0, 1, 2 = throttle −1, 0, +1.
fn mc_episodes(agent: &mut dyn McAgent, episodes: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    (0..episodes)
        .map(|_| {
            let (mut x, mut v) = (rng.random_range(-0.6..-0.4), 0.0f64);
            let mut a = agent.start(rng, [x as f32, v as f32]);
            for t in 1..=100_000 {
                (x, v) = mc_step(x, v, a as f64 - 1.0);
                if x >= 0.5 {
                    agent.step(rng, None);
                    return t;
                }
                a = agent.step(rng, Some([x as f32, v as f32]));
            }
            panic!("an episode of over 100 000 steps");
        })
        .collect()
}

/// The learner under test, set up as the book does through the public API: an origin
/// at 0 (tiles3's anchoring), a fixed α, ε = 0, and trace pruning `prune`.
struct LearnerAgent {
    l: Sarsa,
    tr: Traces,
    phi: Phi,
    phi_next: Phi,
    a: usize,
}

impl LearnerAgent {
    fn new(lambda: f32, alpha8: f32, prune: f32) -> Self {
        let layout = FeatureLayout {
            kind: FeatureKind::Tiles,
            n: Divisions::PerDim(vec![8, 8]),
            tilings: 8,
            hash_size: None,
            origin: Some(vec![0.0, 0.0]),
            bounds: vec![MC_X, MC_V],
        };
        let config = SarsaConfig {
            gamma: 1.0,
            lambda,
            alpha: alpha8 / 8.0,
            adaptive_step: false,
            traces: TraceKind::Replacing,
            epsilon: Epsilon::Constant(0.0),
            default_prior: 0.0,
            trace_prune: prune,
        };
        let l = Sarsa::new(config, FeatureMap::from_layout(&layout).unwrap(), 3).unwrap();
        let (tr, phi, phi_next) = (l.new_traces(), l.new_phi(), l.new_phi());
        Self {
            l,
            tr,
            phi,
            phi_next,
            a: 0,
        }
    }
}

impl McAgent for LearnerAgent {
    fn start(&mut self, rng: &mut ChaCha8Rng, s: [f32; 2]) -> usize {
        self.l.start_episode(&mut self.tr);
        self.l.features().encode(&s, &mut self.phi);
        self.a = self.l.choose(&self.phi, rng);
        self.a
    }

    fn step(&mut self, rng: &mut ChaCha8Rng, s: Option<[f32; 2]>) -> usize {
        let Some(s) = s else {
            self.l.update(&mut self.tr, &self.phi, self.a, -1.0, None);
            return 0;
        };
        self.l.features().encode(&s, &mut self.phi_next);
        let a2 = self.l.choose(&self.phi_next, rng);
        let next = Some((&self.phi_next, a2));
        self.l.update(&mut self.tr, &self.phi, self.a, -1.0, next);
        std::mem::swap(&mut self.phi, &mut self.phi_next);
        self.a = a2;
        a2
    }
}

/// The book's Sarsa(λ) with replacing traces for binary features (§12.7), written out
/// over a tiles3 index hash table and full weight and trace vectors:
/// δ = R + γq̂(S′, A′) − q̂(S, A), z ← γλz then z_i = 1 on the active features,
/// w ← w + αδz; greedy, ties to the lowest action (the learner's rule).
struct BookAgent {
    iht: std::collections::HashMap<(usize, i64, i64, usize), usize>,
    scale: [f64; 2],
    w: Vec<f32>,
    z: Vec<f32>,
    alpha: f32,
    gl: f32,
    s: [f32; 2],
    a: usize,
}

impl BookAgent {
    fn new(lambda: f32, alpha8: f32) -> Self {
        let scale = |[lo, hi]: [f32; 2]| 8.0 / (hi as f64 - lo as f64);
        Self {
            iht: Default::default(),
            scale: [scale(MC_X), scale(MC_V)],
            w: vec![0.0; 4096],
            z: vec![0.0; 4096],
            alpha: alpha8 / 8.0,
            gl: 1.0 * lambda,
            s: [0.0; 2],
            a: 0,
        }
    }

    /// tiles3's `tiles(iht, 8, [8x/1.7, 8ẋ/0.14], [a])`: indices in order of first use.
    fn features(&mut self, s: [f32; 2], a: usize) -> [usize; 8] {
        let floats = [s[0] as f64 * self.scale[0], s[1] as f64 * self.scale[1]];
        std::array::from_fn(|k| {
            let c = tiles3_coords(&floats, 8, k);
            let next = self.iht.len();
            *self.iht.entry((k, c[0], c[1], a)).or_insert(next)
        })
    }

    fn q(&mut self, s: [f32; 2], a: usize) -> f32 {
        let f = self.features(s, a);
        f.iter().fold(0.0f32, |q, &i| q + self.w[i])
    }

    fn greedy(&mut self, s: [f32; 2]) -> usize {
        let mut best = (0, f32::NEG_INFINITY);
        for a in 0..3 {
            let q = self.q(s, a);
            if q > best.1 {
                best = (a, q);
            }
        }
        best.0
    }
}

impl McAgent for BookAgent {
    fn start(&mut self, _: &mut ChaCha8Rng, s: [f32; 2]) -> usize {
        self.z.fill(0.0);
        (self.s, self.a) = (s, self.greedy(s));
        self.a
    }

    fn step(&mut self, _: &mut ChaCha8Rng, s2: Option<[f32; 2]>) -> usize {
        let (s, a) = (self.s, self.a);
        let q = self.q(s, a);
        let (q_next, a2) = match s2 {
            None => (0.0, 0),
            Some(s2) => {
                let a2 = self.greedy(s2);
                (self.q(s2, a2), a2)
            }
        };
        let delta = -1.0 + 1.0 * q_next - q;
        for v in self.z.iter_mut() {
            *v *= self.gl;
        }
        for i in self.features(s, a) {
            self.z[i] = self.z[i].max(1.0);
        }
        let step = self.alpha * delta;
        for (w, &z) in self.w.iter_mut().zip(&self.z) {
            *w += step * z;
        }
        if let Some(s2) = s2 {
            (self.s, self.a) = (s2, a2);
        }
        a2
    }
}

#[test]
fn mountain_car_matches_the_book_algorithm_step_for_step() {
    // The same episode lengths, to the step, as the written-out algorithm: the grid
    // (per-dimension n, origin), no pruning and ε = 0 without random draws make the
    // learner the book's Sarsa(λ) bit for bit.
    for (lambda, seed) in [(0.9, 1), (0.0, 2)] {
        let mut ours = LearnerAgent::new(lambda, 0.5, 0.0);
        let ours = mc_episodes(&mut ours, 30, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut book = BookAgent::new(lambda, 0.5);
        let book = mc_episodes(&mut book, 30, &mut ChaCha8Rng::seed_from_u64(seed));
        assert_eq!(ours, book, "λ = {lambda}");
        assert!(ours[0] > 300 && ours[29] < 300, "λ = {lambda}: {ours:?}");
    }
}

#[test]
fn mountain_car_early_steps_match_the_book() {
    // Mean steps per episode over the first 50 episodes, Sarsa(λ) with replacing traces,
    // λ = 0.9, α = 0.5/8 (Fig. 12.10): 214.5 ± 0.8 over 100 runs of the book's set-up.
    // Here 30 other runs (214.1 ± 1.6 when written), with the default trace pruning
    // (1e-4), within three standard errors of both. Accumulating traces (≈ 235) or
    // λ = 0 (≈ 283) would fail it.
    let runs = 30;
    let means: Vec<f64> = (0..runs)
        .map(|r| {
            let mut agent = LearnerAgent::new(0.9, 0.5, DEFAULT_TRACE_PRUNE);
            let steps = mc_episodes(&mut agent, 50, &mut ChaCha8Rng::seed_from_u64(100 + r));
            steps.iter().sum::<usize>() as f64 / 50.0
        })
        .collect();
    let mean = means.iter().sum::<f64>() / runs as f64;
    let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
    let se = (var / runs as f64).sqrt();
    let tol = 3.0 * (se * se + 0.8 * 0.8).sqrt();
    assert!(
        (mean - 214.5).abs() < tol,
        "mean {mean:.1} ± {se:.1} over {runs} runs; the book's set-up gives 214.5 ± 0.8"
    );
}
