//! `foil_authors.rules`: foil as the paper's reference code decides it, beside `foil.rules` at each
//! boundary where the two differ (and where they agree).

mod common;
use common::*;

use piste_rules::{Agent, Referee, RuleSet};

fn both(events: &[(u32, &str, &str)]) -> (Outcome, Outcome) {
    (
        run(&sport("foil"), &[], events),
        run(&sport("foil_authors"), &[], events),
    )
}

#[test]
fn a_foul_after_a_touch_overrides_it() {
    let (foil, authors) = both(&[(10, "touch", "left"), (20, "out", "left")]);
    assert_eq!(foil.state, "hit(left)");
    assert_eq!(authors.state, "foul(left)");
    assert_eq!(authors.rewards, [-5.0, 5.0]);
    // The episode still ends extra_steps after the first decisive step.
    assert_eq!(
        (authors.decided_step, authors.end_step),
        (Some(10), Some(40))
    );
    // The opponent going out turns a touch into the opponent's foul; a double too.
    let (_, a) = both(&[(10, "touch", "left"), (12, "out", "right")]);
    assert_eq!(a.state, "foul(right)");
    let (_, a) = both(&[
        (10, "touch", "left"),
        (10, "touch", "right"),
        (30, "out", "left"),
    ]);
    assert_eq!(a.state, "foul(left)");
}

#[test]
fn a_second_fouler_later_makes_a_foul_by_both_and_touches_after_a_foul_count_for_nothing() {
    let (foil, authors) = both(&[(5, "out", "right"), (20, "out", "left")]);
    assert_eq!(foil.state, "foul(right)");
    assert_eq!(authors.state, "double_foul");
    assert_eq!(authors.rewards, [-5.0, -5.0]);
    let (_, a) = both(&[
        (5, "out", "right"),
        (6, "touch", "left"),
        (7, "touch", "right"),
    ]);
    assert_eq!(a.state, "foul(right)");
    assert_eq!(a.rewards, [5.0, -5.0]);
}

#[test]
fn the_time_limit_overrides_from_the_step_after_it() {
    // Undecided: a timeout on step 601 (foil's clock: step 600), the episode 30 steps later.
    let (foil, authors) = both(&[]);
    assert_eq!(
        (foil.state.as_str(), foil.decided_step),
        ("timeout", Some(600))
    );
    assert_eq!(
        (authors.state.as_str(), authors.decided_step),
        ("timeout", Some(601))
    );
    assert_eq!(authors.end_step, Some(631));
    // A touch on step 600 counts, and still turns into a timeout on step 601.
    let (foil, authors) = both(&[(600, "touch", "left")]);
    assert_eq!(foil.state, "hit(left)");
    assert_eq!(
        (authors.state.as_str(), authors.decided_step),
        ("timeout", Some(600))
    );
    assert_eq!(authors.rewards, [-5.0, -5.0]);
    // A touch early enough to end the episode before the limit is a win.
    let (_, a) = both(&[(570, "touch", "left")]);
    assert_eq!((a.state.as_str(), a.end_step), ("hit(left)", Some(600)));
    let (_, a) = both(&[(571, "touch", "left")]);
    assert_eq!(a.state, "timeout");
}

#[test]
fn where_the_two_agree() {
    for events in [
        vec![(10, "touch", "left")],
        vec![(10, "touch", "left"), (40, "touch", "right")],
        vec![(10, "touch", "left"), (10, "touch", "right")],
        vec![(10, "out", "left"), (10, "out", "right")],
        vec![(10, "out", "left")],
    ] {
        let (foil, authors) = both(&events);
        assert_eq!(
            (&foil.state, foil.rewards, foil.end_step),
            (&authors.state, authors.rewards, authors.end_step),
            "{events:?}"
        );
    }
}

fn set_tips(m: &mut FixedMeasure, rules: &RuleSet, left_tip_y: f64, right_tip_y: f64) {
    m.set(rules, Agent::Left, "sword_tip", [0.0, left_tip_y, 0.0]);
    m.set(rules, Agent::Right, "sword_tip", [0.0, right_tip_y, 0.0]);
}

/// The nearness bonus is paid only on steps where it did not rise, the opponent-near penalty only
/// where it did not fall; foil pays both on every step.
#[test]
fn the_nearness_terms_are_gated_on_their_change() {
    let rules = sport("foil_authors");
    let mut m = FixedMeasure::new(&rules);
    for (who, y) in [(Agent::Right, 1.0), (Agent::Left, -1.0)] {
        m.set(&rules, who, "target0", [0.0, y, -0.3]);
        m.set(&rules, who, "target1", [0.15, y, 0.1]);
        m.set(&rules, who, "target2", [-0.15, y, 0.1]);
    }
    let mut r = Referee::new(&rules, &rules.default_params());
    // (left's tip y, right's tip y) per step: left approaches, holds, retreats; right retreats,
    // holds, approaches.
    let steps = [(0.0, -0.3), (0.3, 0.0), (0.3, 0.0), (0.1, -0.2)];
    let mut got = Vec::new();
    for (l, rt) in steps {
        set_tips(&mut m, &rules, l, rt);
        r.step(&[], Some(&m));
        let t = r.term_values(Agent::Left);
        got.push((t[0], t[1]));
    }
    let mean_d = |tip_y: f64, y: f64| {
        [[0.0, y, -0.3], [0.15, y, 0.1], [-0.15, y, 0.1]]
            .iter()
            .map(|p: &[f64; 3]| (p[0].powi(2) + (p[1] - tip_y).powi(2) + p[2].powi(2)).sqrt())
            .sum::<f64>()
            / 3.0
    };
    let near = |tip_y: f64| -(0.5 * (mean_d(tip_y, 1.0) - 0.1)).max(0.0) + 0.2;
    let threat = |tip_y: f64| {
        1.5 * (-5.0 * (mean_d(tip_y, -1.0) - 0.05))
            .max(-5.0)
            .exp()
            .min(1.0)
    };
    // Step 1 pays both (no step before it: no change); step 2: left came closer, so the bonus
    // rose (not paid), and right retreated (the threat fell: not paid); step 3: no change, both
    // paid; step 4: left retreated (paid), right came closer (paid).
    let want = [
        (near(0.0), -threat(-0.3)),
        (0.0, 0.0),
        (near(0.3), -threat(0.0)),
        (near(0.1), -threat(-0.2)),
    ];
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g.0 - w.0).abs() < 1e-12 && (g.1 - w.1).abs() < 1e-12,
            "step {}: {g:?} vs {w:?}",
            i + 1
        );
    }
    assert!(got[1] == (0.0, 0.0) && got[0].0 != 0.0 && got[0].1 != 0.0);
}

#[test]
fn its_contacts_are_read_once_per_step() {
    assert!(sport("foil_authors").contacts_per_step());
    assert!(!sport("foil").contacts_per_step());
}
