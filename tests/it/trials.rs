//! The thesis's robot trials in simulation: the bundled trial files read, every pose
//! run (or refused with a reason), without noise as `eval` would run it.

use wholearm::engine::PolicyKind;
use wholearm::eval::Evaluation;
use wholearm::scenario::Scenario;
use wholearm::trials::{run_trials, TrialFile, TrialPolicy};

use crate::common::{load, repo_root, DUAL, SINGLE};

fn moderate(sc: &Scenario) -> wholearm::scenario::NoiseSpec {
    let file = repo_root().join("scenarios/noise/moderate.ron");
    sc.with_noise(Some(&file), std::path::Path::new("test"))
        .unwrap()
        .noise
}

#[test]
fn bundled_trials_run_beside_the_thesis_columns() {
    for (file, thesis_real, thesis_sim) in [(DUAL, 9, 4), (SINGLE, 6, 3)] {
        let sc = load(file);
        let trials = TrialFile::load(&repo_root().join("scenarios/trials").join(file)).unwrap();
        assert_eq!(trials.trials.len(), 10);
        // The thesis's totals, as its tables print them.
        assert_eq!(trials.trials.iter().filter(|t| t.real).count(), thesis_real);
        assert_eq!(
            trials.trials.iter().filter(|t| t.simulated).count(),
            thesis_sim
        );
        for relative in [false, true] {
            let results = run_trials(
                &sc,
                &moderate(&sc),
                &TrialPolicy::Base,
                &trials,
                2,
                relative,
                0,
                16,
                0,
            )
            .unwrap();
            assert_eq!(results.len(), 10);
            for r in &results {
                match (&r.refused, &r.nominal) {
                    (Some(reason), None) => assert!(!reason.is_empty()),
                    (None, Some(rec)) => {
                        assert_eq!(rec.start, r.start);
                        assert_eq!(r.repeats, 2);
                        assert!((0.0..=1.0).contains(&r.success_probability));
                        assert!(r.hold_rate <= r.success_probability);
                        // Without noise the trial is eval's episode from that pose.
                        let (alone, _) = Evaluation::new(&sc)
                            .starts(vec![r.start])
                            .envs_per_world(1)
                            .threads(1)
                            .run(PolicyKind::Base)
                            .map(|e| (e.records, e.k))
                            .unwrap();
                        assert_eq!(alone[0].outcome, rec.outcome, "trial {}", r.trial.trial);
                    }
                    other => panic!("trial {}: {other:?}", r.trial.trial),
                }
            }
            if relative {
                let shift = sc.test_region.center[1] - trials.thesis_center[1];
                assert!((results[0].start[1] - (trials.trials[0].y + shift)).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn a_malformed_trial_file_names_itself() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.ron");
    std::fs::write(&p, "(task: \"x\", thesis_center: (0, 0), trials: [])").unwrap();
    let e = TrialFile::load(&p).unwrap_err().to_string();
    assert!(e.contains("t.ron") && e.contains("trials"), "{e}");
    std::fs::write(&p, "(task: \"x\",").unwrap();
    assert!(TrialFile::load(&p)
        .unwrap_err()
        .to_string()
        .contains("t.ron"));
}
