//! `if C then A else B`: the value, which branch is evaluated, and its use in every kind of
//! expression.

mod common;
use common::*;

use piste_rules::{Agent, Referee, RuleSet};

const GATED: &str = r#"
agents a, b
model foil
param w = 1
event ev = when step > 1000
priority ev
initial state s { on ev -> t }
terminal state t { winner none  cause c  reward both 0 }
let tipx = x(self.sword_tip)
# Paid only on steps where it did not rise (equality pays).
bonus gated weight w = if tipx - prev(tipx) <= 0 then tipx else 0
# `else if` chains without brackets; a conditional inside an operand in brackets.
bonus sign weight w = if tipx > 0 then 1 else if tipx < 0 then -1 else 0
bonus scaled weight w = 2 * (if tipx > 5 then tipx else 0) + 1
# Only the branch taken is evaluated: no division by zero when tipx is 0.
bonus safe weight w = if tipx != 0 then 1 / tipx else 0
# Lists and points: a fencer's controls, or 0 broadcast; one of two points.
bonus controls weight w = sum(if tipx > 0 then action(self) else 0)
bonus far weight w = dist(if tipx > 0 then self.sword_tip else self.target0, self.target1)
# `prev` inside a branch remembers its value on steps where the other branch is taken.
bonus late weight w = if step > 2 then tipx - prev(tipx) else 0
"#;

fn run_terms(xs: &[f64]) -> Vec<Vec<f64>> {
    let rules = RuleSet::from_str(GATED, "gated.rules").unwrap_or_else(|d| panic!("{d}"));
    let mut r = Referee::new(&rules, &rules.default_params());
    let mut m = FixedMeasure::new(&rules);
    m.actions = [vec![0.5; 10], vec![-1.0; 10]];
    m.set(&rules, Agent::Left, "target0", [0.0, 0.0, 0.0]);
    m.set(&rules, Agent::Left, "target1", [0.0, 0.0, 1.0]);
    let mut out = Vec::new();
    for &x in xs {
        m.set(&rules, Agent::Left, "sword_tip", [x, 0.0, 0.0]);
        r.step(&[], Some(&m));
        assert!(r.non_finite().is_none(), "x = {x}: {:?}", r.non_finite());
        out.push(r.term_values(Agent::Left).to_vec());
    }
    out
}

#[test]
fn a_conditional_pays_the_branch_its_condition_picks() {
    let xs = [3.0, 5.0, 5.0, 2.0, 0.0, -4.0, 7.0];
    let t = run_terms(&xs);
    let gated: Vec<f64> = t.iter().map(|v| v[0]).collect();
    // Step 1: prev is the current value (difference 0, pays); 3 -> 5 rose (0); 5 -> 5 equal (pays);
    // then falls pay; -4 -> 7 rose.
    assert_eq!(gated, [3.0, 0.0, 5.0, 2.0, 0.0, -4.0, 0.0]);
    let sign: Vec<f64> = t.iter().map(|v| v[1]).collect();
    assert_eq!(sign, [1.0, 1.0, 1.0, 1.0, 0.0, -1.0, 1.0]);
    let scaled: Vec<f64> = t.iter().map(|v| v[2]).collect();
    assert_eq!(scaled, [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 15.0]);
    let safe: Vec<f64> = t.iter().map(|v| v[3]).collect();
    assert_eq!(safe, [1.0 / 3.0, 0.2, 0.2, 0.5, 0.0, -0.25, 1.0 / 7.0]);
    let controls: Vec<f64> = t.iter().map(|v| v[4]).collect();
    assert_eq!(controls, [5.0, 5.0, 5.0, 5.0, 0.0, 0.0, 5.0]);
    // dist(tip at (x, 0, 0), (0, 0, 1)) when x > 0, else dist(target0, target1) = 1.
    let far: Vec<f64> = t.iter().map(|v| v[5]).collect();
    let want: Vec<f64> = xs
        .iter()
        .map(|&x| {
            if x > 0.0 {
                (x * x + 1.0f64).sqrt()
            } else {
                1.0
            }
        })
        .collect();
    assert_eq!(far, want);
    let late: Vec<f64> = t.iter().map(|v| v[6]).collect();
    assert_eq!(late, [0.0, 0.0, 0.0, -3.0, -2.0, -4.0, 11.0]);
}

/// In guards and match rewards: the branch not taken makes no draw, so the draws that follow are
/// the same as in a file with only the taken branch.
#[test]
fn only_the_branch_taken_draws_in_a_guard_and_a_match_reward() {
    let with_cond = r#"
agents left, right
model foil
param k = 1
event hit = when step >= 2
priority hit
initial state idle { on hit if (if k > 0 then random() < 2 else coin()) -> done }
terminal state done { winner none  cause c  outcome draw  reward both if k > 0 then random() else 100 + random() }
"#;
    let plain = r#"
agents left, right
model foil
param k = 1
event hit = when step >= 2
priority hit
initial state idle { on hit if random() < 2 -> done }
terminal state done { winner none  cause c  outcome draw  reward both random() }
"#;
    let a = RuleSet::from_str(with_cond, "c.rules").unwrap_or_else(|d| panic!("{d}"));
    let b = RuleSet::from_str(plain, "p.rules").unwrap_or_else(|d| panic!("{d}"));
    let oa = run(&a, &[], &[]);
    let ob = run(&b, &[], &[]);
    assert_eq!(oa.state, "done");
    assert_eq!(oa.rewards, ob.rewards);
    assert!(
        oa.rewards[0] > 0.0 && oa.rewards[0] < 1.0,
        "{:?}",
        oa.rewards
    );
    // The other branch: a different value, and still a deterministic one.
    let oc = run(&a, &[("k", 0.0)], &[]);
    assert!(oc.rewards[0] >= 100.0, "{:?}", oc.rewards);
    assert_eq!(oc.rewards, run(&a, &[("k", 0.0)], &[]).rewards);
}

#[test]
fn a_conditional_may_be_a_truth_value_in_an_event_condition() {
    let text = r#"
agents a, b
model foil
param early = 1
event ev = when if early > 0 then step >= 3 else step >= 5
priority ev
initial state s { on ev -> t }
terminal state t { winner none  cause c  reward both 0 }
"#;
    let rules = RuleSet::from_str(text, "ev.rules").unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(run(&rules, &[], &[]).decided_step, Some(3));
    assert_eq!(run(&rules, &[("early", 0.0)], &[]).decided_step, Some(5));
}

/// A 10,000-link `else if` chain is a repetition for the parser (no stack overflow) and is refused
/// by the expression depth cap with a diagnostic.
#[test]
fn a_very_long_else_if_chain_is_refused_cleanly() {
    let mut e = String::from("bonus z weight w = ");
    for i in 0..10_000 {
        e.push_str(&format!("if step == {i} then {i} else "));
    }
    e.push('0');
    let text = format!("{}\n{e}\n", &GATED[..GATED.find("let tipx").unwrap()]);
    let d = RuleSet::from_str(&text, "long.rules").expect_err("too deep");
    assert!(d.to_string().contains("nests deeper than"), "{d}");
    // 100 `if`s that never meet a `then` fail at once too.
    let text = format!(
        "{}\nbonus z weight w = {}1\n",
        &GATED[..GATED.find("let tipx").unwrap()],
        "if ".repeat(10_000)
    );
    let d = RuleSet::from_str(&text, "ifs.rules").expect_err("syntax");
    assert!(d.to_string().contains("error"), "{d}");
}
