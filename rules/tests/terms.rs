//! Shaped reward terms and `when` events over measured bodies.

mod common;
use common::*;

use piste_rules::{Agent, Event, Referee, RuleSet};

fn foil_measure(rules: &RuleSet) -> FixedMeasure {
    let mut m = FixedMeasure::new(rules);
    // Left's tip 0.3 m in front of right's targets; right's tip far from left's.
    for (name, p) in [
        ("target0", [0.0, 1.0, -0.3]),
        ("target1", [0.15, 1.0, 0.1]),
        ("target2", [-0.15, 1.0, 0.1]),
    ] {
        m.set(rules, Agent::Right, name, p);
    }
    for (name, p) in [
        ("target0", [0.0, -1.0, -0.3]),
        ("target1", [0.15, -1.0, 0.1]),
        ("target2", [-0.15, -1.0, 0.1]),
    ] {
        m.set(rules, Agent::Left, name, p);
    }
    m.set(rules, Agent::Left, "sword_tip", [0.0, 0.7, 0.0]);
    m.set(rules, Agent::Right, "sword_tip", [0.0, -0.2, 0.0]);
    m.actions = [vec![0.5; 10], vec![-1.0; 10]];
    m
}

fn mean_dist(tip: [f64; 3], pts: &[[f64; 3]]) -> f64 {
    pts.iter()
        .map(|p| {
            ((tip[0] - p[0]).powi(2) + (tip[1] - p[1]).powi(2) + (tip[2] - p[2]).powi(2)).sqrt()
        })
        .sum::<f64>()
        / pts.len() as f64
}

#[test]
fn foil_terms_follow_equations_2_to_5_with_their_signs() {
    let rules = sport("foil");
    let names: Vec<&str> = rules
        .reward_terms()
        .iter()
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(names, ["agent_near", "opponent_near", "energy"]);
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    let v = r.step(&[], Some(&m));
    assert_eq!(v.match_reward, [0.0, 0.0]);
    let right_t = [[0.0, 1.0, -0.3], [0.15, 1.0, 0.1], [-0.15, 1.0, 0.1]];
    let left_t = [[0.0, -1.0, -0.3], [0.15, -1.0, 0.1], [-0.15, -1.0, 0.1]];
    let d = mean_dist([0.0, 0.7, 0.0], &right_t);
    let d2 = mean_dist([0.0, -0.2, 0.0], &left_t);
    let agent_near = -(0.5 * (d - 0.1)).max(0.0) + 0.2;
    let opponent_near = 1.5 * (-5.0 * (d2 - 0.05_f64)).exp().min(1.0);
    let energy = 10.0 * 0.25;
    let t = r.term_values(Agent::Left);
    assert!((t[0] - agent_near).abs() < 1e-12, "{t:?}");
    assert!(
        (t[1] + opponent_near).abs() < 1e-12,
        "opponent_near is a penalty: {t:?}"
    );
    assert!((t[2] + 0.02 * energy).abs() < 1e-12, "{t:?}");
    for a in Agent::BOTH {
        let sum = r.term_values(a).iter().fold(0.0, |acc, v| acc + v);
        assert_eq!(
            r.reward(a).to_bits(),
            sum.to_bits(),
            "reward = match + terms, added in order"
        );
    }
    // Right's energy uses right's actions.
    assert!((r.term_values(Agent::Right)[2] + 0.02 * 10.0).abs() < 1e-12);
}

#[test]
fn a_zero_weight_switches_a_term_off_and_no_measure_means_zero_terms() {
    let rules = sport("foil");
    let params = rules
        .resolve_params(&[("w_energy".into(), 0.0), ("w_agent_near".into(), 0.0)])
        .unwrap();
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &params);
    r.step(&[], Some(&m));
    assert_eq!(r.term_values(Agent::Left)[0], 0.0);
    assert_eq!(r.term_values(Agent::Left)[2].abs(), 0.0);
    assert!(r.term_values(Agent::Left)[1] != 0.0);
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], None);
    assert!(r.term_values(Agent::Left).iter().all(|v| *v == 0.0));
}

#[test]
fn terms_are_paid_every_step_including_the_extra_steps_and_the_match_reward_once() {
    let rules = sport("foil");
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    let touch = Event {
        event: rules.event_by_name("touch").unwrap(),
        agent: Agent::Left,
        substep: Event::END_OF_STEP,
    };
    let mut v = r.step(&[touch], Some(&m));
    let mut steps = 1;
    let mut paid = 0;
    while !v.done {
        v = r.step(&[], Some(&m));
        steps += 1;
        assert!(r.term_values(Agent::Left)[0] != 0.0);
        if v.match_reward != [0.0, 0.0] {
            paid += 1;
        }
    }
    assert_eq!((steps, paid), (31, 1));
    let sum = r
        .term_values(Agent::Left)
        .iter()
        .fold(v.match_reward[0], |acc, x| acc + x);
    assert_eq!(r.reward(Agent::Left).to_bits(), sum.to_bits());
}

#[test]
fn out_is_the_reference_geometric_test_on_the_torso_centre() {
    let rules = sport("foil");
    for (x, out) in [
        (0.0, false),
        (0.53, false),
        (0.54, true),
        (-0.55, true),
        (0.7, true),
    ] {
        let mut m = foil_measure(&rules);
        m.set(&rules, Agent::Right, "shoulder_pan", [x, 1.0, -0.1]);
        let mut r = Referee::new(&rules, &rules.default_params());
        let v = r.step(&[], Some(&m));
        let name = rules.state_name(v.state);
        assert_eq!(name == "foul(right)", out, "x = {x}: {name}");
    }
}

const PREV_RULES: &str = r#"
agents a, b
model foil
param w = 1
event ev = when step > 1000
priority ev
initial state s { on ev -> t }
terminal state t { winner none  cause c  reward both 0 }
let tipx = x(self.sword_tip)
bonus speed weight w = tipx - prev(tipx)
bonus lag2 weight w = prev(prev(tipx))
"#;

#[test]
fn prev_reads_the_previous_step_and_starts_at_the_current_value() {
    let rules = RuleSet::from_str(PREV_RULES, "prev.rules").unwrap();
    let mut r = Referee::new(&rules, &rules.default_params());
    let mut m = FixedMeasure::new(&rules);
    let xs = [1.0, 3.0, 6.0, 10.0];
    let mut got = Vec::new();
    for x in xs {
        m.set(&rules, Agent::Left, "sword_tip", [x, 0.0, 0.0]);
        r.step(&[], Some(&m));
        got.push((r.term_values(Agent::Left)[0], r.term_values(Agent::Left)[1]));
    }
    assert_eq!(got, vec![(0.0, 1.0), (2.0, 1.0), (3.0, 1.0), (4.0, 3.0)]);
    // A step without measurements breaks the chain: the next one starts again from the current value.
    r.step(&[], None);
    m.set(&rules, Agent::Left, "sword_tip", [20.0, 0.0, 0.0]);
    r.step(&[], Some(&m));
    assert_eq!(r.term_values(Agent::Left)[0], 0.0);
    r.reset();
    r.step(&[], Some(&m));
    assert_eq!(r.term_values(Agent::Left)[0], 0.0);
}

#[test]
fn identical_runs_hash_identically_and_different_ones_do_not() {
    use std::hash::Hasher;
    let rules = sport("foil");
    let hash_of = |shift: f64| {
        let mut m = foil_measure(&rules);
        m.set(&rules, Agent::Left, "sword_tip", [0.0, 0.7 + shift, 0.0]);
        let mut r = Referee::new(&rules, &rules.default_params());
        for _ in 0..5 {
            r.step(&[], Some(&m));
        }
        let mut h = std::collections::hash_map::DefaultHasher::new();
        r.hash_state(&mut h);
        h.finish()
    };
    assert_eq!(hash_of(0.0), hash_of(0.0));
    assert_ne!(hash_of(0.0), hash_of(1e-9));
}

#[test]
fn conditions_on_the_clock_fire_without_a_measure() {
    let rules = RuleSet::from_str(
        &PREV_RULES.replace("step > 1000", "step >= 3"),
        "clock.rules",
    )
    .unwrap();
    let o = run(&rules, &[], &[]);
    assert_eq!((o.state.as_str(), o.decided_step), ("t", Some(3)));
}

/// A shaped term or an event condition whose value is NaN or infinite is reported, naming it, the
/// fencer and the step, rather than paid as a reward or read as `false`.
#[test]
fn a_non_finite_term_or_condition_is_reported_with_its_name_and_step() {
    let foil = format!("{}/../rules/sports/foil.rules", env!("CARGO_MANIFEST_DIR"));
    let term = format!(
        "include \"{foil}\"\nparam w = 1\n\
         bonus inv weight w = 1 / (x(self.shoulder_pan) - x(self.shoulder_pan))\n"
    );
    let rules = RuleSet::from_str(&term, "inv.rules").unwrap_or_else(|d| panic!("{d}"));
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], Some(&m));
    let nf = r.non_finite().expect("reported");
    assert_eq!(
        (nf.what.as_str(), nf.step, nf.agent),
        ("reward term `inv`", 1, Some(Agent::Left))
    );
    assert!(nf.value.is_infinite() || nf.value.is_nan());
    let msg = nf.to_string();
    assert!(
        msg.contains("reward term `inv`") && msg.contains("at step 1"),
        "{msg}"
    );
    // A reset clears it.
    r.reset();
    assert!(r.non_finite().is_none());

    let cond = format!(
        "include \"{foil}\"\nlet ratio = 0 / (x(self.shoulder_pan) - x(self.shoulder_pan))\n\
         event out = when ratio > 1\n"
    );
    let rules = RuleSet::from_str(&cond, "cond.rules").unwrap_or_else(|d| panic!("{d}"));
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], Some(&m));
    assert_eq!(
        r.non_finite().map(|n| n.what.as_str()),
        Some("the condition of event `out`")
    );
    // The shipped sport itself stays finite: the same measure reports nothing (a negative control).
    let rules = sport("foil");
    let m = foil_measure(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    r.step(&[], Some(&m));
    assert!(r.non_finite().is_none());
}

/// After `on_guard` (a pose reset), `prev(X)` is X's current value, as after a reset: a potential
/// difference is 0 on the step after the reset, not the jump of the bodies.
#[test]
fn prev_starts_afresh_after_a_pose_reset() {
    let text = "agents left, right\nmodel foil\n\
        event reset_now = when step == 2\npriority reset_now\n\
        initial state idle { on reset_now do on_guard  when step > 100 -> end }\n\
        terminal state end { winner none cause c outcome draw reward both 0 }\n\
        param w = 1\nbonus moved weight w = x(self.sword_tip) - prev(x(self.sword_tip))\n";
    let rules = RuleSet::from_str(text, "prev.rules").unwrap_or_else(|d| panic!("{d}"));
    let mut m = FixedMeasure::new(&rules);
    let mut r = Referee::new(&rules, &rules.default_params());
    let mut moved = Vec::new();
    for x in [0.0, 1.0, 0.25, 0.5] {
        m.set(&rules, Agent::Left, "sword_tip", [x, 0.0, 0.0]);
        let v = r.step(&[], Some(&m));
        assert_eq!(v.on_guard, v.step == 2);
        moved.push(r.term_values(Agent::Left)[0]);
    }
    // Step 1: no previous step (0); step 2: 1 - 0; step 3, after the reset at step 2: 0, not 0.25 - 1;
    // step 4: 0.5 - 0.25.
    assert_eq!(moved, [0.0, 1.0, 0.0, 0.25]);
}
