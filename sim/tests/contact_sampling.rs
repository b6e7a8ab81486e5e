//! `contacts per step`: the engine reads contacts from the last physics substep of each step only.
//! Until a match is decided the physics does not depend on the rules, so the same seeds and actions
//! play the same motion under both readings, and a touch read once per step is one the reading
//! after every substep also saw on that step: the per-step match is decided no earlier.

mod common;

use std::sync::Arc;

use common::{Actions, rules, sport_file};
use piste_rules::{Agent, RuleSet};
use piste_sim::{FENCING_ACTION_SIZE, Match, MatchSpec, built_in_policy};

fn per_step_foil() -> Arc<RuleSet> {
    let text = format!("include \"{}\"\ncontacts per step\n", sport_file("foil"));
    let r = RuleSet::from_str_in(&text, "foil_per_step.rules", piste_sim::vocabulary())
        .unwrap_or_else(|d| panic!("{d}"));
    assert!(r.contacts_per_step());
    Arc::new(r)
}

/// The first decisive step and the state reached there, for one seeded match of a lunging left
/// fencer against random actions from a noisy start.
fn decided(rules: &Arc<RuleSet>, seed: u64) -> (Option<u32>, String) {
    let params = rules.resolve_params(&[]).unwrap();
    let mut m = Match::new(MatchSpec::new(rules.clone(), params, 0.1).unwrap());
    m.reset_episode(seed, 0, 0);
    let mut rng = piste_sim::episode_rng(seed, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut actions = Actions::new(seed);
    let mut a = [0.0; FENCING_ACTION_SIZE];
    for _ in 0..700 {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let (_, right) = actions.next();
        let o = *m.step(&a, &right).unwrap();
        if let Some(step) = o.verdict.decided_step {
            return (Some(step), rules.state_name(o.verdict.state).to_string());
        }
    }
    (None, String::new())
}

#[test]
fn contacts_read_once_per_step_decide_no_earlier_and_sometimes_later() {
    let substep = rules("foil");
    assert!(!substep.contacts_per_step());
    let per_step = per_step_foil();
    let mut later = 0;
    let mut same = 0;
    for seed in 0..60 {
        let (a, sa) = decided(&substep, seed);
        let (b, sb) = decided(&per_step, seed);
        match (a, b) {
            (Some(x), Some(y)) if x == y => {
                assert_eq!(sa, sb, "seed {seed}: the same step, the same state");
                same += 1;
            }
            (Some(x), Some(y)) => {
                assert!(y > x, "seed {seed}: per step decided at {y}, before {x}");
                later += 1;
            }
            (Some(_), None) => later += 1,
            (None, Some(y)) => panic!("seed {seed}: decided at {y} only when read per step"),
            (None, None) => {}
        }
    }
    assert!(same > 0, "most touches last a whole step");
    assert!(
        later > 0,
        "no touch shorter than a step in 60 matches ({same} alike)"
    );
}
