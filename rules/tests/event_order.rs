//! `first(WHO)`: which fencer's instance of a rule's event happened earlier in the step, from the
//! substep each event carries; first tip wins, written in the rule file.

mod common;
use common::*;

use std::hash::Hasher;

use piste_rules::{Agent, Event, Referee, RuleSet};

/// Foil with a same-step double decided by which tip landed first; a tie stays a double.
fn first_tip_wins() -> RuleSet {
    let text = format!(
        "include \"{}\"\n\
         terminal state hit(self) {{\n  winner self\n  cause touch\n  outcome win\n  \
         reward self win_reward, opponent lose_reward\n  \
         on touch by opponent if since_entry == 0 and first(self)\n  \
         on touch by opponent if since_entry == 0 and first(opponent) -> hit(opponent)\n  \
         on touch by opponent if since_entry <= counter_window do score opponent -> double\n}}\n",
        sport_path("foil").display()
    );
    RuleSet::from_str(&text, "first.rules").unwrap_or_else(|d| panic!("{d}"))
}

/// Touches at step 10 by each fencer at the substeps given (None: no substep in the script).
fn same_step(left: Option<u8>, right: Option<u8>) -> String {
    let one = |who: &str, s: Option<u8>| match s {
        Some(k) => format!(r#"{{"step": 10, "event": "touch", "agent": "{who}", "substep": {k}}}"#),
        None => format!(r#"{{"step": 10, "event": "touch", "agent": "{who}"}}"#),
    };
    format!("[{}, {}]", one("left", left), one("right", right))
}

#[test]
fn the_tip_that_landed_first_wins_a_same_step_double() {
    let rules = first_tip_wins();
    let state = |l, r| run_script_json(&rules, &same_step(l, r), &[], 0).state;
    assert_eq!(state(Some(1), Some(3)), "hit(left)");
    assert_eq!(state(Some(3), Some(1)), "hit(right)");
    assert_eq!(state(Some(0), Some(4)), "hit(left)");
    // Level, or with no times at all: neither is first, and it stays a double.
    assert_eq!(state(Some(2), Some(2)), "double");
    assert_eq!(state(None, None), "double");
    // A timed touch happened before an untimed one, which belongs to the end of the step.
    assert_eq!(state(None, Some(4)), "hit(right)");
    // A counter-touch on a later step is a double as in foil.
    let later = r#"[{"step": 10, "event": "touch", "agent": "left", "substep": 3},
                    {"step": 12, "event": "touch", "agent": "right", "substep": 0}]"#;
    assert_eq!(run_script_json(&rules, later, &[], 0).state, "double");
    // Foil itself, which never reads the times, calls every same-step double a double.
    let foil = sport("foil");
    assert_eq!(
        run_script_json(&foil, &same_step(Some(1), Some(3)), &[], 0).state,
        "double"
    );
}

#[test]
fn a_by_both_rule_may_ask_which_came_first() {
    let text = "agents left, right\nmodel foil\n\
        event touch = contact self.sword_tip -> opponent.shoulder_pan\npriority touch\n\
        initial state idle {\n  on touch by both if first(left) -> won(left)\n  \
        on touch by both if first(right) -> won(right)\n  on touch by both -> level\n  \
        on touch -> won(self)\n}\n\
        terminal state won(self) { winner self cause touch outcome win reward self 1, opponent -1 }\n\
        terminal state level { winner none cause double outcome draw reward both 0 }\n";
    let rules = RuleSet::from_str(text, "both.rules").unwrap_or_else(|d| panic!("{d}"));
    let state = |l, r| run_script_json(&rules, &same_step(l, r), &[], 0).state;
    assert_eq!(state(Some(4), Some(2)), "won(right)");
    assert_eq!(state(Some(0), Some(2)), "won(left)");
    assert_eq!(state(Some(2), Some(2)), "level");
    // Ordered, with no rule left to warn about.
    assert_eq!(rules.warnings().to_string(), "");
}

/// The referee's state hash after one step with left's and right's touches at these substeps.
fn hash_after(rules: &RuleSet, left: u8, right: u8) -> u64 {
    let touch = rules.event_by_name("touch").unwrap();
    let mut r = Referee::new(rules, &rules.default_params());
    r.step(
        &[
            Event {
                event: touch,
                agent: Agent::Left,
                substep: left,
            },
            Event {
                event: touch,
                agent: Agent::Right,
                substep: right,
            },
        ],
        None,
    );
    let mut h = std::collections::hash_map::DefaultHasher::new();
    r.hash_state(&mut h);
    h.finish()
}

#[test]
fn the_event_times_are_hashed_only_where_the_file_reads_them() {
    // Foil does not read them: times that decide nothing leave its state as it was.
    let foil = sport("foil");
    assert_eq!(hash_after(&foil, 1, 3), hash_after(&foil, 2, 2));
    // A file that reads them hashes them, even where they end in the same state.
    let rules = first_tip_wins();
    assert_eq!(hash_after(&rules, 1, 3), hash_after(&rules, 1, 3));
    assert_ne!(hash_after(&rules, 1, 3), hash_after(&rules, 0, 3));
}

#[test]
fn an_event_reported_twice_in_a_step_keeps_its_earliest_time() {
    let rules = first_tip_wins();
    // Left at 4 and again at 0, right at 2: left's first contact was at 0, so left was first.
    let script = r#"[{"step": 10, "event": "touch", "agent": "left", "substep": 4},
                     {"step": 10, "event": "touch", "agent": "right", "substep": 2},
                     {"step": 10, "event": "touch", "agent": "left", "substep": 0}]"#;
    assert_eq!(run_script_json(&rules, script, &[], 0).state, "hit(left)");
}

#[test]
fn a_substep_out_of_range_in_a_script_is_refused() {
    let rules = first_tip_wins();
    for bad in ["254", "-1", "1.5", "\"2\""] {
        let text =
            format!(r#"[{{"step": 3, "event": "touch", "agent": "left", "substep": {bad}}}]"#);
        let e = piste_rules::Script::from_json(&rules, text.as_bytes())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("\"substep\" must be a whole number from 0 to 253"),
            "{bad}: {e}"
        );
    }
}
