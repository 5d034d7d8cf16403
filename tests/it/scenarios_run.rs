//! Every bundled scenario runs, and the reference scenarios keep the task honest.

use crate::common;

use common::{assert_record_sane, bundled_files, load, run_once, DUAL, SINGLE};
use wholearm::components::Outcome;
use wholearm::engine::PolicyKind;
use wholearm::eval::{Evaluation, Summary};
use wholearm::scenario::Scenario;

/// A few test points of each scenario: two corners, the middle, the far corner.
const POINTS: [usize; 4] = [0, 9, 55, 99];

#[test]
fn every_bundled_scenario_runs_base_and_random_episodes() {
    let files = bundled_files();
    assert!(files.len() >= 7, "bundled scenarios: {files:?}");
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let pts = sc.test_region.starts(sc.test_region.rotation);
        assert_eq!(pts.len(), 100, "{name}: test points");
        let starts: Vec<[f32; 3]> = POINTS.iter().map(|&i| pts[i]).collect();
        for (policy, seed) in [(PolicyKind::Base, 0), (PolicyKind::Random, 11)] {
            let recs = run_once(&sc, policy, starts.clone(), seed);
            for (r, s) in recs.iter().zip(&starts) {
                let what = format!("{name} {policy:?} from {s:?}");
                assert_record_sane(&sc, r, &what);
                assert_eq!(r.start, *s, "{what}");
                assert_eq!(r.episode, 0, "{what}");
                if r.outcome == Outcome::Timeout {
                    assert_eq!(r.steps, sc.control.action_cap, "{what}");
                }
                if r.outcome == Outcome::TooFar {
                    let (x, y) = (r.final_pose[0], r.final_pose[1]);
                    // The pose is the body origin; the test is on the centre of mass,
                    // which for the bundled outlines is within a few cm of it.
                    assert!(
                        (x * x + y * y).sqrt() > sc.reach() - 0.1,
                        "{what}: too far at {:?}",
                        r.final_pose
                    );
                }
            }
            let s = Summary::from_records(&sc.name, "p", &recs, 0.0, seed, 1);
            assert!(
                s.mean_return.is_finite() && s.mean_steps.is_finite(),
                "{name}"
            );
            eprintln!(
                "{name} {policy:?}: {:?}",
                recs.iter().map(|r| r.outcome).collect::<Vec<_>>()
            );
        }
    }
}

#[test]
fn reference_base_policy_success_rates_are_honest() {
    // docs/REFERENCE.md: the base policy must succeed on 20% to 80% of the test points.
    // The thesis's goal, the first closure (the bundled files make the goal a grasp that
    // holds, which the base policy reaches less often).
    for file in [SINGLE, DUAL] {
        let mut sc = load(file);
        sc.hold.goal = wholearm::scenario::GoalCondition::Closure;
        let recs = Evaluation::new(&sc)
            .rotation(sc.test_region.rotation)
            .envs_per_world(1)
            .run(PolicyKind::Base)
            .expect("evaluate")
            .records;
        assert_eq!(recs.len(), 100);
        for (i, r) in recs.iter().enumerate() {
            assert_eq!(r.env as usize, i, "{file}: records in test-point order");
            assert_record_sane(&sc, r, file);
        }
        let s = Summary::from_records(&sc.name, "base", &recs, 0.0, 0, 1);
        eprintln!(
            "{file}: base success {:.0}%, failures {:?}",
            100.0 * s.success_rate,
            s.failures
        );
        assert!(
            (0.2..=0.8).contains(&s.success_rate),
            "{file}: base policy success {} outside [0.2, 0.8]",
            s.success_rate
        );
        let f = &s.failures;
        assert_eq!(
            s.successes + f.timeout + f.arms_touch + f.too_far + f.non_finite,
            100
        );
        assert_eq!(f.non_finite, 0, "{file}");
    }
}
