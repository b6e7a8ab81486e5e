//! `%` and `//`: their values (as Python's for floats), their precedence, a counter that every second
//! foul resets through them, and division by zero, refused when the divisor is a constant and
//! reported as a fault of the rule file when it comes out 0 on a step.

mod common;
use common::*;

use piste_rules::{Agent, NonFiniteKind, Referee, RuleSet};

/// The value of `expr` as `at start` sets it into a counter.
fn value(expr: &str) -> f64 {
    let text = format!(
        "agents left, right\nmodel foil\nvar v(self) = 0\nat start do set v(both) {expr}\n\
         event e = when step > 1000\npriority e\ninitial state s {{ on e -> t }}\n\
         terminal state t {{ winner none cause c outcome draw reward both 0 }}\n"
    );
    let rules = RuleSet::from_str(&text, "value.rules").unwrap_or_else(|d| panic!("{expr}: {d}"));
    let r = Referee::new(&rules, &rules.default_params());
    r.var(Agent::Left, 0)
}

#[test]
fn remainder_and_floor_division_round_down_as_python_does() {
    for (expr, want) in [
        ("7 % 3", 1.0),
        ("-7 % 3", 2.0),
        ("7 % -3", -2.0),
        ("-7 % -3", -1.0),
        ("7.5 % 2", 1.5),
        ("6 % 3", 0.0),
        ("7 // 2", 3.0),
        ("-7 // 2", -4.0),
        ("7 // -2", -4.0),
        ("6 // 3", 2.0),
        ("7.5 // 2", 3.0),
        // One level with `*` and `/`, left to right; `^` and unary minus bind tighter.
        ("1 + 7 % 3 * 2", 3.0),
        ("2 * 7 // 4", 3.0),
        ("7 // 2 ^ 2", 1.0),
        ("-7 // 2 * 2", -8.0),
        ("10 / 4 // 1", 2.0),
    ] {
        assert_eq!(value(expr), want, "{expr}");
    }
    // Quotient and remainder agree: a = (a // b) * b + a % b, for every sign.
    for a in -9..=9 {
        for b in [-4, -3, -1, 1, 2, 5] {
            let q = value(&format!("{a} // {b}"));
            let m = value(&format!("{a} % {b}"));
            assert_eq!(q * f64::from(b) + m, f64::from(a), "{a}, {b}");
            assert!(m == 0.0 || (m < 0.0) == (b < 0), "{a} % {b} = {m}");
        }
    }
}

/// A sport where every second time a fencer goes out concedes a touch: a count of outs, whose
/// remainder by 2 says which time this is.
const EVERY_SECOND: &str = "agents left, right\nmodel foil\n\
    param every = 2\n\
    var outs(self) = 0\n\
    event out = when step > 1000\n\
    timer clock\npriority out > clock\nat start do start clock 100\n\
    initial state fencing {\n\
      on out if outs(self) % every == every - 1 do add outs(self) 1, score opponent, on_guard\n\
      on out do add outs(self) 1, on_guard\n\
      on clock -> over\n\
    }\n\
    terminal state over { winner none cause time outcome timeout reward both 0 }\n";

#[test]
fn every_second_foul_concedes_a_touch() {
    let rules = RuleSet::from_str(EVERY_SECOND, "every.rules").unwrap_or_else(|d| panic!("{d}"));
    let outs: Vec<(u32, &str, &str)> = (1..=5).map(|k| (10 * k, "out", "left")).collect();
    let o = run(&rules, &[], &outs);
    // Outs 2 and 4 concede; 1, 3 and 5 do not.
    assert_eq!(o.score, [0, 2], "{o:?}");
    // Every third instead: only the third.
    let o = run(&rules, &[("every", 3.0)], &outs);
    assert_eq!(o.score, [0, 1], "{o:?}");
}

#[test]
fn a_divisor_that_comes_out_0_on_a_step_is_a_fault_naming_the_guard_and_the_step() {
    let rules = RuleSet::from_str(EVERY_SECOND, "every.rules").unwrap_or_else(|d| panic!("{d}"));
    let params = rules.resolve_params(&[("every".into(), 0.0)]).unwrap();
    let mut r = Referee::new(&rules, &params);
    let out = piste_rules::Event {
        event: rules.event_by_name("out").unwrap(),
        agent: Agent::Right,
        substep: piste_rules::Event::END_OF_STEP,
    };
    r.step(&[], None);
    assert!(r.non_finite().is_none(), "nothing divided yet");
    r.step(&[out], None);
    let nf = r.non_finite().expect("reported");
    assert_eq!(
        (nf.kind, nf.step, nf.agent),
        (NonFiniteKind::Condition, 2, Some(Agent::Right))
    );
    assert_eq!(
        nf.to_string(),
        "the guard `outs(self) % every == every - 1` in state `fencing` compares a NaN or infinite \
         value for right at step 2; a condition must compare finite values (a division by zero?)"
    );
    // The default divisor divides: the same step reports nothing (a negative control).
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], None);
    r.step(&[out], None);
    assert!(r.non_finite().is_none(), "{:?}", r.non_finite());
}

#[test]
fn a_zero_divisor_in_a_term_or_a_match_reward_is_a_fault_too() {
    let text = "agents left, right\nmodel foil\nparam k = 0\nparam w = 1\n\
        event e = when step >= 2\npriority e\n\
        initial state s { on e -> t }\n\
        terminal state t { winner none cause c outcome draw reward both 10 // k }\n\
        bonus b weight w = x(self.hat) % k\n";
    let rules = RuleSet::from_str(text, "zero.rules").unwrap_or_else(|d| panic!("{d}"));
    let m = FixedMeasure::new(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], Some(&m));
    let nf = r.non_finite().expect("the term");
    assert_eq!(
        (nf.kind, nf.what.as_str()),
        (NonFiniteKind::Term, "reward term `b`")
    );
    // Without bodies, the match reward on the last step.
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], None);
    r.step(&[], None);
    let nf = r.non_finite().expect("the match reward");
    assert_eq!(
        (nf.kind, nf.what.as_str(), nf.step),
        (
            NonFiniteKind::MatchReward,
            "the match reward of state `t`",
            2
        )
    );
    let params = rules.resolve_params(&[("k".into(), 3.0)]).unwrap();
    let mut r = Referee::new(&rules, &params);
    r.step(&[], Some(&m));
    let v = r.step(&[], Some(&m));
    assert!(r.non_finite().is_none(), "{:?}", r.non_finite());
    assert_eq!(v.match_reward, [3.0, 3.0]);
}

#[test]
fn a_constant_divisor_of_0_is_refused_when_the_file_is_checked() {
    for (expr, op) in [
        ("7 % 0", "%"),
        ("7 // (2 - 2)", "//"),
        ("7 / -0.0", "/"),
        ("7 % (0 * 3 ^ 2)", "%"),
    ] {
        let text = format!(
            "agents left, right\nmodel foil\nparam w = 1\nbonus b weight w = x(self.hat) + {expr}\n"
        );
        let d = RuleSet::from_str(&text, "zero.rules")
            .unwrap_err()
            .to_string();
        assert!(
            d.contains(&format!(
                "division by zero: the divisor of `{op}` is always 0"
            )),
            "{expr}: {d}"
        );
    }
    // A divisor that is not a constant is left to the steps (a parameter may be overridden).
    let text = "agents left, right\nmodel foil\nparam w = 1\nparam k = 0\n\
        bonus b weight w = x(self.hat) % k + 7 % (1 - 0)\n";
    let d = RuleSet::from_str(text, "zero.rules")
        .unwrap_err()
        .to_string();
    assert!(!d.contains("division by zero"), "{d}");
}
