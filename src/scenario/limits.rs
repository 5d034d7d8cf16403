//! Upper bounds on every size that drives an allocation or the running time.
//!
//! One place for the numbers: scenario validation ([`Scenario::validate`]), the command
//! line (`--envs`, `--threads`, `--hash-size`, …) and policy files
//! ([`crate::run::train::load_policy`]) all refuse what exceeds them, before anything is
//! allocated. Each bound says what it protects and why it sits where it does; the error
//! messages quote it.
//!
//! [`Scenario::validate`]: super::Scenario::validate

use super::FieldError;
use crate::learner::{FeatureKind, FeatureLayout, LearnerError};

/// Longest scenario `name`, characters (it names output folders and heads every report).
pub const MAX_NAME_CHARS: usize = 256;

/// Largest weight table of one learner, bytes: features per action × actions × 4 bytes
/// (`f32`). 4 GiB = 2^30 weights. The table is allocated whole (zeros, committed by the
/// OS as it is touched), saved whole and loaded whole; RBF learners hold a dense trace
/// of the same size per environment.
pub const MAX_WEIGHT_BYTES: u64 = 4 << 30;

/// Most offset tilings: every decision encodes every tiling (d coordinates each), and
/// every environment keeps buffers of one entry per tiling. Sutton's tile coder is used
/// with a few dozen; 1024 is far beyond any use and keeps those buffers small.
pub const MAX_TILINGS: usize = 1024;

/// Most RBF features n^d: an RBF encoding is dense, so every decision evaluates and
/// every update touches all of them for every action (2^20 features × 27 actions is
/// about 28 million multiply-adds per update, some 10 ms).
pub const MAX_RBF_FEATURES: u64 = 1 << 20;

/// Most test points per side (`test_region.grid`): an evaluation runs all grid² points
/// at once, one environment each, and an environment alone in its physics world takes
/// about 130 KiB: 100² points take about 1.3 GB.
pub const MAX_TEST_GRID: usize = 100;

/// Most episodes per pass of the region case (`training.region`): a pass is one batch.
pub const MAX_REGION_STARTS: usize = 100_000;

/// Most training passes (`learner.episodes`, `--episodes` of `train` and `sweep`).
pub const MAX_PASSES: usize = 100_000;

/// Most envs that train one learner together (`learner.envs`): each holds its own
/// traces and a physics world's share, so this bounds a training batch's memory.
pub const MAX_LEARNER_ENVS: usize = 4096;

/// Most training episodes of one run (passes × episodes per pass): every one is kept as
/// a record (about 100 bytes) and written to `train_episodes.csv` (about as much again).
pub const MAX_TRAINING_EPISODES: u64 = 10_000_000;

/// Most rapier solver iterations per physics step (`physics.solver_iterations`): a step
/// costs about this many contact and joint solves, so the running time grows with it;
/// 64 is sixteen times the default of 4.
pub const MAX_SOLVER_ITERATIONS: usize = 64;

/// Shortest physics step, s (`physics.dt`): the simulated time of an action is at most
/// `step_cap × dt`, and the running time of an episode grows as 1/dt; 1e-4 s is 10 kHz,
/// 167 times finer than the default 1/60 s.
pub const MIN_DT: f32 = 1e-4;

/// Longest physics step, s (`physics.dt`): the PD motors and contacts are integrated
/// explicitly per step; beyond 0.1 s (6 times the default) links move several
/// centimetres per step and pass through the object.
pub const MAX_DT: f32 = 0.1;

/// Most convex parts of a compound object: 2 arms × at most 4 links + the torso
/// = 9 robot bodies, each touching a part in at most 2 points, so 8 parts make at most
/// 144 contact points, [`crate::grasp::closure::MAX_CLOSURE_CONTACTS`]: the force-closure test
/// then sees every contact.
pub const MAX_OBJECT_PARTS: usize = 8;

/// Most force directions of the hold test (`hold.directions`): each is a run of its
/// own from the grasp state.
pub const MAX_HOLD_DIRECTIONS: u32 = 64;

/// Most physics steps of one hold test, (`hold.directions` + 2 torques) × the steps of
/// `hold.duration`: every recorded goal state runs them in a world of its own. The
/// default is 10 × 30 = 300 steps (a few milliseconds); 20 000 is about a second per
/// goal state.
pub const MAX_HOLD_STEPS: u64 = 20_000;

/// Most worker threads (`--threads`): beyond any machine's core count.
pub const MAX_THREADS: usize = 1024;

/// Most environments of one `run` or `bench` (`--envs`): about 26 KiB each packed 64 to
/// a world, about 130 KiB alone, so 65 536 envs take 1.7 to 8.5 GB.
pub const MAX_ENVS: usize = 65_536;

/// Most environments per physics world (`--envs-per-world`): one world's broad phase
/// and solver grow with it, and its cells lie ever farther from the origin, where `f32`
/// positions lose the sub-millimetre precision the contact tolerance needs.
pub const MAX_ENVS_PER_WORLD: usize = 1024;

/// Most episodes of one `run` (`--episodes`): counters stay exact far below `u64`.
pub const MAX_RUN_EPISODES: u64 = 1_000_000_000_000;

/// Most seeds of one `sweep` or `experiment` (`--seeds`).
pub const MAX_SEEDS: usize = 10_000;

/// A learner size over a limit: the learner setting at fault (`tiles`, `tilings` or
/// `hash_size`) and why, with the sizes and the limit.
fn too_big(field: &'static str, reason: String) -> Result<u64, FieldError> {
    Err(FieldError::new(field, reason))
}

/// Bytes as a short figure (`4.3 GB`, `512 MiB` style: decimal units, one decimal).
fn bytes(b: u128) -> String {
    match b {
        b if b >= 1_000_000_000_000 => format!("{:.1} TB", b as f64 / 1e12),
        b if b >= 1_000_000_000 => format!("{:.1} GB", b as f64 / 1e9),
        b => format!("{:.1} MB", b as f64 / 1e6),
    }
}

/// Checks a learner's feature `layout` against the limits before anything is built;
/// returns the weight count (features × `actions`). The features are the layout's own
/// count ([`FeatureLayout::num_features`]: no allocation, O(d)); this adds the limits
/// and names the setting to change.
///
/// Tiles: `tilings` in 1..=[`MAX_TILINGS`] and a tile index within 64 bits. RBFs:
/// `n^dims` ≤ [`MAX_RBF_FEATURES`]. Both: features × `actions` × 4 bytes ≤
/// [`MAX_WEIGHT_BYTES`]. Zero sizes are refused too.
pub fn learner_size(layout: &FeatureLayout, actions: usize) -> Result<u64, FieldError> {
    let dims = layout.bounds.len();
    let d = u32::try_from(dims).unwrap_or(u32::MAX);
    let hash_size = layout.hash_size;
    match layout.n.check(dims) {
        Ok(()) => {}
        Err(LearnerError::ZeroDivisions) => return too_big("tiles", "must be ≥ 1, got 0".into()),
        Err(e) => return too_big("tiles", e.to_string()),
    }
    let n = (0..dims).map(|i| layout.n.get(i)).max().unwrap_or(0);
    let tilings = layout.tilings;
    match layout.kind {
        FeatureKind::Tiles => {
            if !(1..=MAX_TILINGS).contains(&tilings) {
                return too_big(
                    "tilings",
                    format!("{tilings} tilings: must lie in 1..={MAX_TILINGS} (MAX_TILINGS)"),
                );
            }
            if hash_size == Some(0) {
                return too_big("hash_size", "must be ≥ 1, got 0".into());
            }
        }
        FeatureKind::Rbf => {
            if (n as u64)
                .checked_pow(d)
                .is_none_or(|f| f > MAX_RBF_FEATURES)
            {
                return too_big(
                    "tiles",
                    format!(
                        "{n}^{dims} RBF centres: more than {MAX_RBF_FEATURES} \
                         (MAX_RBF_FEATURES; every decision evaluates them all)"
                    ),
                );
            }
        }
    }
    let features = match layout.num_features() {
        Ok(f) => f as u64,
        Err(e) => {
            let (field, fix) = match (layout.kind, hash_size) {
                (FeatureKind::Tiles, None) => ("tiles", "lower tiles or tilings, or set hash_size"),
                (FeatureKind::Tiles, Some(_)) => ("tiles", "lower tiles"),
                (FeatureKind::Rbf, _) => ("tiles", "lower tiles"),
            };
            return too_big(
                field,
                format!("{e}: the tile index must fit 64 bits; {fix}"),
            );
        }
    };
    let weights = u128::from(features) * actions as u128;
    let need = weights * 4;
    if need > u128::from(MAX_WEIGHT_BYTES) || actions == 0 {
        let most = MAX_WEIGHT_BYTES / 4 / actions.max(1) as u64;
        let (field, what, fix) = match (layout.kind, hash_size) {
            (FeatureKind::Tiles, Some(_)) => (
                "hash_size",
                format!("hash_size {features}"),
                format!("at most {most}"),
            ),
            (FeatureKind::Tiles, None) => (
                "tiles",
                format!("{features} tile features"),
                "lower tiles or tilings, or set hash_size".to_string(),
            ),
            (FeatureKind::Rbf, _) => (
                "tiles",
                format!("{features} RBF features"),
                "lower tiles".to_string(),
            ),
        };
        if actions == 0 {
            return too_big(field, "a learner needs at least one action".into());
        }
        return too_big(
            field,
            format!(
                "{what} × {actions} actions × 4 bytes = {} of weights, more than the 4 GiB \
                 limit (MAX_WEIGHT_BYTES); {fix}",
                bytes(need)
            ),
        );
    }
    Ok(weights as u64)
}

/// The first `max` characters of `text`, with `…` and the full length when cut: for
/// printing names that come from files.
pub fn shorten(text: &str, max: usize) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(max) {
        None => text.into(),
        Some((at, _)) => format!("{}… ({} characters)", &text[..at], text.chars().count()).into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_learners_fit_and_oversized_ones_name_their_setting() {
        // Dual-arm box: 9 state dims, 27 actions, 4 tilings of n = 4.
        let size = |kind, n, tilings, hash_size, dims: usize, actions| {
            let layout = FeatureLayout {
                kind,
                n: crate::learner::Divisions::Uniform(n),
                tilings,
                hash_size,
                origin: None,
                bounds: vec![[0.0, 1.0]; dims],
            };
            learner_size(&layout, actions)
        };
        assert_eq!(
            size(FeatureKind::Tiles, 4, 4, None, 9, 27),
            Ok(5u64.pow(9) * 4 * 27)
        );
        let e = size(FeatureKind::Tiles, 4, 4, Some(1_000_000_000), 9, 27).unwrap_err();
        assert_eq!(e.field, "hash_size");
        assert!(e.reason.contains("4 GiB") && e.reason.contains("at most 39768215"));
        let e = size(FeatureKind::Tiles, 4, 100_000_000, None, 9, 27).unwrap_err();
        assert_eq!(e.field, "tilings");
        let e = size(FeatureKind::Tiles, 4, usize::MAX, Some(16), 9, 27).unwrap_err();
        assert_eq!(e.field, "tilings");
        let e = size(FeatureKind::Tiles, 1 << 40, 1, Some(16), 9, 27).unwrap_err();
        assert!(e.reason.contains("64 bits"), "{}", e.reason);
        assert_eq!(e.field, "tiles");
        let e = size(FeatureKind::Rbf, 100, 1, None, 9, 27).unwrap_err();
        assert!(e.reason.contains("RBF"), "{}", e.reason);
        assert!(size(FeatureKind::Tiles, 4, 4, Some(0), 9, 27).is_err());
        assert!(size(FeatureKind::Tiles, 0, 4, None, 9, 27).is_err());
        assert!(size(FeatureKind::Tiles, 4, 4, Some(usize::MAX), 9, 27).is_err());
        // The count is the layout's own: a tiling origin off the grid adds a division.
        let mut shifted = FeatureLayout {
            kind: FeatureKind::Tiles,
            n: crate::learner::Divisions::Uniform(4),
            tilings: 4,
            hash_size: None,
            origin: Some(vec![0.1; 2]),
            bounds: vec![[0.0, 1.0]; 2],
        };
        let features = shifted.num_features().unwrap() as u64;
        assert_eq!(learner_size(&shifted, 3), Ok(features * 3));
        assert!(features > 5 * 5 * 4);
        shifted.origin = None;
        assert_eq!(learner_size(&shifted, 3), Ok(5 * 5 * 4 * 3));
    }

    #[test]
    fn shorten_cuts_on_characters() {
        assert_eq!(shorten("abc", 5), "abc");
        assert_eq!(shorten("ééééé", 2), "éé… (5 characters)");
    }
}
