//! The engine gives each contact event the physics substep in which it first happened, so that a
//! rule file can tell which of two same-step touches landed first (`first(...)`).

mod common;

use std::collections::BTreeSet;
use std::sync::Arc;

use common::{Actions, sport_file};
use piste_rules::{Agent, RuleSet};
use piste_sim::{FENCING_ACTION_SIZE, FRAME_SKIP, Match, MatchSpec, built_in_policy};

fn foil(extra: &str) -> Arc<RuleSet> {
    let text = format!("include \"{}\"\n{extra}\n", sport_file("foil"));
    Arc::new(
        RuleSet::from_str_in(&text, "order.rules", piste_sim::vocabulary())
            .unwrap_or_else(|d| panic!("{d}")),
    )
}

/// The substeps of the `touch` events of a lunging left fencer against random actions, until the
/// match is decided.
fn touch_substeps(rules: &Arc<RuleSet>, seed: u64) -> Vec<u8> {
    let touch = rules.event_by_name("touch").unwrap();
    let params = rules.default_params();
    let mut m = Match::new(MatchSpec::new(rules.clone(), params, 0.1).unwrap());
    m.reset_episode(seed, 0, 0);
    let mut rng = piste_sim::episode_rng(seed, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut actions = Actions::new(seed);
    let mut a = [0.0; FENCING_ACTION_SIZE];
    let mut out = Vec::new();
    for _ in 0..700 {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let (_, right) = actions.next();
        let o = *m.step(&a, &right).unwrap();
        out.extend(
            m.events()
                .iter()
                .filter(|e| e.event == touch)
                .map(|e| e.substep),
        );
        if o.verdict.decided {
            break;
        }
    }
    out
}

#[test]
fn a_contact_event_carries_the_substep_of_its_first_contact() {
    let rules = foil("");
    let mut seen = BTreeSet::new();
    for seed in 0..20 {
        for s in touch_substeps(&rules, seed) {
            assert!(usize::from(s) < FRAME_SKIP, "seed {seed}: substep {s}");
            seen.insert(s);
        }
    }
    // Touches begin at any substep, not only at a step's first or last.
    assert!(seen.len() >= 2, "substeps seen: {seen:?}");
}

#[test]
fn contacts_read_once_per_step_all_come_from_the_last_substep() {
    let rules = foil("contacts per step");
    let mut n = 0;
    for seed in 0..20 {
        for s in touch_substeps(&rules, seed) {
            assert_eq!(usize::from(s), FRAME_SKIP - 1, "seed {seed}");
            n += 1;
        }
    }
    assert!(n > 0, "no touch in 20 matches");
}

#[test]
fn a_file_that_reads_the_order_plays_as_foil_where_no_two_touches_share_a_step() {
    // First tip wins: a same-step double goes to the tip that landed first. Against a lunge and
    // random actions, touches rarely share a step, so the matches decide as foil's do, while the
    // referee's hash now covers the step's event times.
    let first_wins = foil(
        "terminal state hit(self) {\n  winner self\n  cause touch\n  outcome win\n  \
         reward self win_reward, opponent lose_reward\n  \
         on touch by opponent if since_entry == 0 and first(self)\n  \
         on touch by opponent if since_entry == 0 and first(opponent) -> hit(opponent)\n  \
         on touch by opponent if since_entry <= counter_window do score opponent -> double\n}\n",
    );
    let plain = foil("");
    for seed in 0..6 {
        let run = |rules: &Arc<RuleSet>| {
            let params = rules.default_params();
            let mut m = Match::new(MatchSpec::new(rules.clone(), params, 0.1).unwrap());
            m.reset_episode(seed, 0, 0);
            let mut actions = Actions::new(seed);
            let mut hashes = Vec::new();
            for _ in 0..200 {
                let (l, r) = actions.next();
                if m.step(&l, &r).unwrap().terminated() {
                    break;
                }
                hashes.push(m.state_hash());
            }
            (m.outcome().verdict.state, m.step_count(), hashes)
        };
        let (sa, na, ha) = run(&first_wins);
        let (sb, nb, hb) = run(&plain);
        assert_eq!((sa, na), (sb, nb), "seed {seed}");
        assert_ne!(
            ha, hb,
            "seed {seed}: the event times are hashed only where they are read"
        );
    }
}
