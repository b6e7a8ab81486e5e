//! Per-fencer variables, seeded draws, `prev` of a list, and the warning where the agent order of a
//! plain-state `when` rule can decide the outcome.

mod common;
use common::*;

use std::hash::Hasher;

use piste_rules::{Agent, Event, Referee, RuleSet};

fn compile(text: &str) -> RuleSet {
    RuleSet::from_str(text, "test.rules").unwrap_or_else(|d| panic!("{d}"))
}

fn ev(rules: &RuleSet, name: &str, agent: Agent) -> Event {
    Event {
        event: rules.event_by_name(name).unwrap(),
        agent,
        substep: Event::END_OF_STEP,
    }
}

const CARDS: &str = "agents left, right\nmodel foil\n\
    var cards(self) = 1\nflag warned(self)\n\
    event out = contact self.sword_tip -> opponent.hat\n\
    event touch = contact self.sword_tip -> opponent.shoulder_pan\n\
    priority touch > out\n\
    initial state play {\n\
      on out if warned(self) do add cards(self) 2, on_guard\n\
      on out do raise warned(self), on_guard\n\
      on touch if cards(opponent) >= 3 -> won(self)\n\
      on touch do lower warned(both), set cards(self) cards(self) * 10\n\
      when cards(self) >= 100 and cards(self) > cards(opponent) -> won(self)\n\
    }\n\
    terminal state won(self) { winner self cause c outcome win reward self cards(self), opponent -cards(opponent) }\n";

#[test]
fn variables_start_at_their_value_change_by_actions_and_persist_across_on_guard() {
    let rules = compile(CARDS);
    let names: Vec<(&str, bool, f64)> = rules
        .vars()
        .iter()
        .map(|v| (v.name.as_str(), v.flag, v.init))
        .collect();
    assert_eq!(names, [("cards", false, 1.0), ("warned", true, 0.0)]);
    let mut r = Referee::new(&rules, &rules.default_params());
    let out = ev(&rules, "out", Agent::Left);
    let touch = ev(&rules, "touch", Agent::Left);
    assert_eq!((r.var(Agent::Left, 0), r.var(Agent::Left, 1)), (1.0, 0.0));
    // A first out raises the flag (a pose reset, which keeps the variables); a second adds 2.
    assert!(r.step(&[out], None).on_guard);
    assert_eq!((r.var(Agent::Left, 0), r.var(Agent::Left, 1)), (1.0, 1.0));
    r.step(&[out], None);
    assert_eq!(r.var(Agent::Left, 0), 3.0);
    assert_eq!((r.var(Agent::Right, 0), r.var(Agent::Right, 1)), (1.0, 0.0));
    // A touch by left: right's cards are 1, so the guard fails; left's flag goes down, cards x10.
    r.step(&[touch], None);
    assert_eq!((r.var(Agent::Left, 0), r.var(Agent::Left, 1)), (30.0, 0.0));
    r.step(&[out], None);
    r.step(&[out], None);
    r.step(&[touch], None);
    // 30 -> 32 -> 320: the `when` rule takes left (exclusive, so no order question) and pays each
    // fencer from its own variable.
    let v = r.step(&[], None);
    assert_eq!(rules.state_name(v.state), "won(left)");
    assert_eq!(v.match_reward, [320.0, -1.0]);
    // A reset starts every variable afresh.
    r.reset();
    assert_eq!((r.var(Agent::Left, 0), r.var(Agent::Left, 1)), (1.0, 0.0));
}

const DRAWS: &str = "agents left, right\nmodel foil\n\
    var heads(self) = 0\n\
    event tick = when step >= 1\npriority tick\n\
    initial state play {\n\
      on tick by left if coin() do add heads(left) 1\n\
      on tick by right if random() < 0.25 do add heads(right) 1\n\
      when step >= 200 -> over\n\
    }\n\
    terminal state over { winner none cause c outcome draw reward both random() }\n";

/// Plays DRAWS under a key: the counts, the draws made and the final state hash.
fn draws_under(rules: &RuleSet, key: Option<u64>) -> (f64, f64, u64, u64, f64) {
    let mut r = Referee::new(rules, &rules.default_params());
    if let Some(k) = key {
        r.seed_draws(k);
        r.reset();
    }
    let mut v = r.verdict();
    while !v.done {
        v = r.step(&[], None);
    }
    let mut h = std::collections::hash_map::DefaultHasher::new();
    r.hash_state(&mut h);
    (
        r.var(Agent::Left, 0),
        r.var(Agent::Right, 0),
        r.draw_count(),
        h.finish(),
        v.match_reward[0],
    )
}

#[test]
fn draws_follow_the_key_and_a_file_without_draws_ignores_it() {
    let rules = compile(DRAWS);
    assert!(rules.draws());
    let key = piste_rules::draw_key(7, 0, 0);
    let a = draws_under(&rules, Some(key));
    assert_eq!(
        a,
        draws_under(&rules, Some(key)),
        "the same key draws the same"
    );
    let b = draws_under(&rules, Some(piste_rules::draw_key(8, 0, 0)));
    assert_ne!(
        (a.0, a.1, a.4),
        (b.0, b.1, b.4),
        "another seed draws otherwise"
    );
    assert_ne!(a.3, b.3, "the stream is part of the state hash");
    assert_ne!(
        a,
        draws_under(&rules, Some(piste_rules::draw_key(7, 0, 1))),
        "another episode"
    );
    // 200 steps: a coin (left) about half the time, a quarter for right; 2 draws a step (a rule
    // whose `by` does not match draws nothing), and two for the match rewards (`both` pays each
    // fencer a draw of its own), in [0, 1).
    assert!(
        (70.0..130.0).contains(&a.0) && (25.0..75.0).contains(&a.1),
        "{a:?}"
    );
    assert_eq!(a.2, 200 * 2 + 2);
    assert!((0.0..1.0).contains(&a.4));
    // A rule set without draws: its hash does not depend on the key (its digests stay as they were).
    let plain = sport("foil_bout");
    assert!(!plain.draws());
    let hash = |key: u64| {
        let mut r = Referee::new(&plain, &plain.default_params());
        r.seed_draws(key);
        r.reset();
        for _ in 0..50 {
            r.step(&[], None);
        }
        let mut h = std::collections::hash_map::DefaultHasher::new();
        r.hash_state(&mut h);
        h.finish()
    };
    assert_eq!(hash(1), hash(2));
}

#[test]
fn a_when_rules_if_is_evaluated_only_once_its_condition_holds() {
    let rules = compile(
        "agents left, right\nmodel foil\n\
         event tick = when step >= 1\npriority tick\n\
         initial state play { when step >= 10 if coin() -> over  when step >= 10 -> over }\n\
         terminal state over { winner none cause c outcome draw reward both 0 }\n",
    );
    let mut r = Referee::new(&rules, &rules.default_params());
    for _ in 0..9 {
        r.step(&[], None);
    }
    assert_eq!(r.draw_count(), 0);
    r.step(&[], None);
    assert_eq!(r.draw_count(), 1);
}

#[test]
fn prev_of_a_list_is_element_wise_and_starts_afresh_after_a_pose_reset() {
    let rules = compile(
        "agents left, right\nmodel foil\n\
         event reset_now = when step == 3\npriority reset_now\n\
         initial state idle { on reset_now do on_guard  when step > 100 -> end }\n\
         terminal state end { winner none cause c outcome draw reward both 0 }\n\
         param w = 1\n\
         penalty jerk weight w = sum((action(self) - prev(action(self))) ^ 2)\n\
         bonus rise weight w = sum(z(self.{hat, sword_tip}) - prev(z(self.{hat, sword_tip})))\n",
    );
    let mut m = FixedMeasure::new(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    let mut got = Vec::new();
    for (k, a) in [[0.0, 0.0], [1.0, -2.0], [1.5, -2.0], [9.0, 9.0], [8.0, 9.0]]
        .iter()
        .enumerate()
    {
        m.actions = [a.to_vec(), vec![0.0; 2]];
        let z = k as f64;
        m.set(&rules, Agent::Left, "hat", [0.0, 0.0, z]);
        m.set(&rules, Agent::Left, "sword_tip", [0.0, 0.0, 2.0 * z]);
        r.step(&[], Some(&m));
        got.push((r.term_values(Agent::Left)[0], r.term_values(Agent::Left)[1]));
    }
    // Jerk: step 1 none (0); step 2: 1 + 4; step 3: 0.25; step 4, after the reset at step 3: 0 (not
    // 7.5^2 + 11^2); step 5: 1. Rise: 0, 1 + 2, 1 + 2, 0 after the reset, 1 + 2.
    assert_eq!(
        got,
        [
            (-0.0, 0.0),
            (-5.0, 3.0),
            (-0.25, 3.0),
            (-0.0, 0.0),
            (-1.0, 3.0)
        ]
    );
}

fn warnings(text: &str) -> String {
    compile(text).warnings().to_string()
}

const BOUT: &str = "agents left, right\nmodel foil\n\
    event touch = contact self.sword_tip -> opponent.shoulder_pan\npriority touch\n\
    terminal state won(self) { winner self cause c outcome win reward self 1, opponent -1 }\n\
    terminal state level { winner none cause c outcome draw reward both 0 }\n";

/// A plain state `play` with these rules, and a way to each terminal state.
fn bout(rules: &str) -> String {
    format!(
        "{BOUT}initial state play {{\n{rules}\n  when step >= 1000 -> level\n  when step >= 999 -> won(left)\n}}\n"
    )
}

#[test]
fn a_when_rule_whose_agent_order_can_decide_the_outcome_is_warned_about_with_its_line() {
    let text = bout("  on touch do score both\n  when score(self) >= 3 -> won(self)");
    let w = warnings(&text);
    assert!(
        w.contains("warning: this `when` rule of state `play` is tried for `left` before `right`")
            && w.contains("--> test.rules:9:8")
            && w.contains("`-> won(self)` depends on which"),
        "{w}"
    );
    // A warning: the file compiles (`rules check` exits 0), and checking it reports the warning.
    let report = piste_rules::check(&write_tmp("order.rules", &text), None)
        .unwrap_or_else(|d| panic!("{d}"));
    assert!(!report.warnings.has_errors());
    assert!(
        report
            .warnings
            .to_string()
            .contains("tried for `left` before `right`"),
        "{}",
        report.warnings
    );
    // An action that depends on the fencer also decides (who scores).
    let text = bout("  on touch do score both\n  when score(self) == 2 do score self");
    assert!(
        warnings(&text).contains("`score` depends on which"),
        "{}",
        warnings(&text)
    );
}

#[test]
fn a_when_rule_whose_order_cannot_decide_is_not_warned_about() {
    for rule in [
        // Exclusive: a strict comparison with its mirror image, or the recorded fencer.
        "when score(self) >= 3 and score(self) > score(opponent) -> won(self)",
        "when score(opponent) < score(self) -> won(self)",
        "when score(self) >= 1 and recorded(self) -> won(self)",
        // The same effect for either fencer.
        "when score(self) >= 3 -> level",
        "when score(self) >= 3 do score both",
    ] {
        let text = bout(&format!("  on touch do score both, record self\n  {rule}"));
        assert_eq!(warnings(&text), "", "{rule}");
    }
    // The shipped sports have none.
    for name in [
        "foil",
        "epee",
        "sabre",
        "foil_bout",
        "foil_right_of_way",
        "foil_cards",
        "foil_authors",
    ] {
        let w = sport(name).warnings().to_string();
        assert!(!w.contains("tried for"), "{name}: {w}");
    }
}

fn write_tmp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("piste-vars-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_counter_pushed_past_the_finite_is_an_error_naming_it_and_its_step() {
    let rules = compile(
        "agents left, right\nmodel foil\nvar big(self) = 0\n\
         event tick = when step >= 1\npriority tick\n\
         initial state play { on tick by right do add big(self) 1e308  when step >= 10 -> over }\n\
         terminal state over { winner none cause c outcome draw reward both 0 }\n",
    );
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], None);
    assert!(r.non_finite().is_none(), "1e308 is finite");
    r.step(&[], None);
    let nf = r.non_finite().expect("inf is not");
    assert_eq!((nf.step, nf.agent), (2, Some(Agent::Right)));
    assert_eq!(
        nf.to_string(),
        "variable `big` became inf for right at step 2; a variable must stay finite"
    );
}
