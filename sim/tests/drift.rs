//! Accumulating start noise (`Drift`): off, the engine starts every episode from the on-guard pose;
//! on, each episode after the first `after_steps` steps starts from the previous start plus fresh
//! noise, the same walk for the same seeds; and a match cut at a step cap counts by its decision.

mod common;

use piste_sim::{
    Drift, FENCING_ACTION_SIZE, Match, MatchSpec, SimulateArgs, SimulateError, simulate,
};

fn start_qpos(m: &Match) -> Vec<f64> {
    m.arena().data().qpos().to_vec()
}

fn starts(drift: Option<Drift>, episodes: u64, steps_each: usize) -> Vec<Vec<f64>> {
    let rules = common::rules("foil");
    let params = rules.resolve_params(&[]).unwrap();
    let spec = MatchSpec::builder(rules, params)
        .drift(drift)
        .build()
        .unwrap();
    let mut m = Match::new(spec);
    let mut out = Vec::new();
    for e in 0..episodes {
        m.reset_episode(7, 0, e);
        out.push(start_qpos(&m));
        for _ in 0..steps_each {
            if m.outcome().terminated() {
                break;
            }
            m.step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
                .unwrap();
        }
    }
    out
}

#[test]
fn the_start_walks_after_the_first_steps_and_not_before() {
    let d = Drift {
        qpos: 0.05,
        qvel: 0.01,
        after_steps: 25,
    };
    let s = starts(Some(d), 6, 10);
    let zero = vec![0.0; s[0].len()];
    // Episodes 0-2 start after 0, 10 and 20 steps in all: no noise yet; episode 3 (30 steps) on: noise.
    assert_eq!(&s[..3], &[zero.clone(), zero.clone(), zero.clone()]);
    assert_ne!(s[3], zero);
    // A walk: each start differs from the one before by at most the half-width, and it accumulates.
    for w in s[3..].windows(2) {
        assert!(
            w[0].iter()
                .zip(&w[1])
                .all(|(a, b)| (a - b).abs() <= 0.05 + 1e-12)
        );
        assert_ne!(w[0], w[1]);
    }
    // Deterministic; and without drift every start is the on-guard pose.
    assert_eq!(s, starts(Some(d), 6, 10));
    assert!(starts(None, 6, 10).iter().all(|q| *q == zero));
}

#[test]
fn drifting_matches_are_not_recorded_and_cut_matches_count_by_their_decision() {
    let mut a = SimulateArgs {
        rules: common::sport_file("foil").into(),
        seed: 3,
        episodes: 4,
        n_envs: 1,
        threads: 1,
        left: "lunge".into(),
        right: "stationary".into(),
        sets: vec![],
        record: Some(std::env::temp_dir().join("piste-drift-never-written")),
        record_count: None,
        random_init: 0.0,
        sample: [false, false],
        drift: Some(Drift {
            qpos: 0.5,
            qvel: 0.1,
            after_steps: 0,
        }),
        episode_cap: None,
        rules_seed: None,
    };
    assert!(matches!(simulate(&a), Err(SimulateError::RecordWithDrift)));
    a.record = None;
    let s = simulate(&a).unwrap();
    assert_eq!(s.outcomes.len(), 4, "per-match outcomes in order");
    // The lunge wins against a still opponent long before 600 steps; cut a step after its touch
    // (its extra steps not played), it still counts as a win, not as a timeout.
    a.drift = None;
    let full = simulate(&a).unwrap();
    assert!(full.outcomes.is_empty());
    assert_eq!(full.counts["win"], 4, "{:?}", full.counts);
    let decided = full.tally.mean_length() as u32 - 30;
    a.episode_cap = Some(decided + 1);
    let cut = simulate(&a).unwrap();
    assert_eq!(cut.counts["win"], 4, "{:?}", cut.counts);
    assert!(cut.mean_length < full.mean_length);
    // Cut before any decision: a timeout.
    a.episode_cap = Some(5);
    assert_eq!(simulate(&a).unwrap().counts["timeout"], 4);
}
