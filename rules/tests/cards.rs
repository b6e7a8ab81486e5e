//! foil_cards.rules on scripted boundary cases through `piste rules run`: a first card warns, later
//! ones give the opponent a touch, and level scores at the time limit start a sudden-death minute
//! whose priority a seeded coin gives.

mod common;
use common::*;

use piste_rules::{Ending, ScriptRun};

/// Runs the sport on `events` with `--set` overrides under `seed`, as `piste rules run` does.
fn run(events: &[(u32, &str, &str)], sets: &[&str], seed: u64) -> ScriptRun {
    let body: Vec<String> = events
        .iter()
        .map(|(s, e, a)| format!(r#"{{"step": {s}, "event": "{e}", "agent": "{a}"}}"#))
        .collect();
    let rules = sport_in_vocabulary("foil_cards");
    run_script_json(&rules, &format!("[{}]", body.join(", ")), sets, seed)
}

/// Left's and right's values of a variable, or their scores.
fn pair(v: &ScriptRun, key: &str) -> (u64, u64) {
    let [l, r] = if key == "score" {
        v.verdict.score.map(f64::from)
    } else {
        v.var(key)
            .unwrap_or_else(|| panic!("no variable {key}"))
            .values
    };
    (l as u64, r as u64)
}

/// The fencer the rules last recorded (the priority holder), by name.
fn recorded(v: &ScriptRun) -> String {
    v.name(v.recorded.expect("a recorded fencer")).to_string()
}

/// A short bout: time runs out at step 100, the overtime at 150.
const SHORT: &[&str] = &["time_limit=100", "overtime_steps=50"];

#[test]
fn the_sport_checks_without_warnings() {
    let report = piste_rules::check(&sport_path("foil_cards"), Some(vocabulary()))
        .unwrap_or_else(|d| panic!("{d}"));
    // Both fencers out on one step of the sudden death is decided by its `by both` rules, not by
    // the agent order: nothing is left for the check to warn about.
    assert!(report.warnings.warnings.is_empty(), "{}", report.warnings);
    let summary = report.summary();
    assert!(summary.contains("var cards(self) = 0"), "{summary}");
}

#[test]
fn a_first_card_warns_and_every_later_one_gives_the_opponent_a_touch() {
    let v = run(&[(10, "out", "left")], SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((1, 0), (0, 0)),
        "{v}"
    );
    let outs = [
        (10, "out", "left"),
        (20, "out", "left"),
        (30, "out", "left"),
    ];
    let v = run(&outs[..2], SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((2, 0), (0, 1)),
        "{v}"
    );
    let v = run(&outs, SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((3, 0), (0, 2)),
        "{v}"
    );
    // Right won on time by its two penalty touches; the cards are each fencer's own.
    assert_eq!(v.state, "won_on_time(right)", "{v}");
    let v = run(&[(10, "out", "left"), (20, "out", "right")], SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((1, 1), (0, 0)),
        "{v}"
    );
}

#[test]
fn cards_persist_across_touches() {
    // A touch at 5 scores at 35 (on guard); a card before it and one after it make two cards.
    let v = run(
        &[
            (2, "out", "right"),
            (5, "touch", "left"),
            (50, "out", "right"),
        ],
        SHORT,
        0,
    );
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((0, 2), (2, 0)),
        "{v}"
    );
}

#[test]
fn level_at_the_time_limit_goes_to_sudden_death_and_priority_wins_it_at_the_end() {
    let v = run(&[], SHORT, 0);
    let holder = recorded(&v);
    assert_eq!(v.state, format!("won_on_priority({holder})"), "{v}");
    assert_eq!(v.winner_name(), Some(holder.as_str()), "{v}");
    assert_eq!(
        (v.verdict.decided_step, v.verdict.ending.map(Ending::kind)),
        (Some(150), Some("win"))
    );
}

#[test]
fn a_touch_that_scores_alone_in_the_overtime_wins_and_a_double_decides_nothing() {
    // Right touches at 120; the window runs out at 150, the overtime's last step: right wins there.
    let v = run(&[(120, "touch", "right")], SHORT, 0);
    assert_eq!(v.state, "won_in_overtime(right)", "{v}");
    assert_eq!(
        (v.verdict.decided_step, pair(&v, "score")),
        (Some(150), (0, 1))
    );
    // A touch on the overtime's last step still counts (touches come before the timer) ...
    let v = run(&[(150, "touch", "left")], SHORT, 0);
    assert_eq!(
        (v.state.as_str(), v.verdict.decided_step),
        ("won_in_overtime(left)", Some(180))
    );
    // ... one a step later comes after the end.
    let v = run(&[(151, "touch", "left")], SHORT, 0);
    assert_eq!(v.ignored.len(), 1, "{v}");
    // A double: back on guard, nothing scored; the minute runs out and priority decides.
    let v = run(&[(120, "touch", "right"), (130, "touch", "left")], SHORT, 0);
    let holder = recorded(&v);
    assert_eq!(v.state, format!("won_on_priority({holder})"), "{v}");
    assert_eq!(pair(&v, "score"), (0, 0), "{v}");
}

#[test]
fn a_penalty_touch_in_the_overtime_wins_for_the_opponent() {
    let v = run(&[(10, "out", "left"), (110, "out", "left")], SHORT, 0);
    assert_eq!(v.state, "won_in_overtime(right)", "{v}");
    assert_eq!(
        (pair(&v, "cards"), v.verdict.decided_step),
        ((2, 0), Some(110))
    );
    // The first card of the overtime only warns.
    let v = run(&[(110, "out", "left")], SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), v.verdict.decided_step),
        ((1, 0), Some(150))
    );
}

/// Both fencers out on one step of the overtime: each is shown the card it would have been shown
/// alone, whichever fencer the engine lists first. Two penalty touches cancel, one wins for the other.
#[test]
fn both_out_in_the_overtime_is_decided_for_both_not_by_the_agent_order() {
    let out_both = |step| [(step, "out", "left"), (step, "out", "right")];
    // A card each before: both penalty touches cancel and the sudden death goes on.
    let both_carded = [
        [(10, "out", "left"), (20, "out", "right")].as_slice(),
        &out_both(110),
    ]
    .concat();
    let v = run(&both_carded, SHORT, 0);
    assert!(v.verdict.decided_step != Some(110), "{v}");
    assert_eq!(
        (pair(&v, "cards"), pair(&v, "score")),
        ((2, 2), (0, 0)),
        "{v}"
    );
    // Only one carded before: the other fencer wins the bout, on either side.
    for (carded, winner) in [("left", "right"), ("right", "left")] {
        let v = run(
            &[[(10, "out", carded)].as_slice(), &out_both(110)].concat(),
            SHORT,
            0,
        );
        assert_eq!(v.state, format!("won_in_overtime({winner})"), "{v}");
        assert_eq!(v.verdict.decided_step, Some(110), "{v}");
    }
    // Neither carded: a first card each, and play goes on.
    let v = run(&out_both(110), SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), v.verdict.decided_step),
        ((1, 1), Some(150)),
        "{v}"
    );
}

#[test]
fn a_touch_pending_at_the_time_limit_resolves_before_any_overtime() {
    // Left touches at 90; the window runs out at 120, after the time limit: left wins on time.
    let v = run(&[(90, "touch", "left")], SHORT, 0);
    assert_eq!(v.state, "won_on_time(left)", "{v}");
    assert_eq!(v.verdict.decided_step, Some(120), "{v}");
}

#[test]
fn the_coin_follows_the_seed() {
    let holders: Vec<String> = (0..24)
        .map(|seed| recorded(&run(&[], SHORT, seed)))
        .collect();
    // The same seed tosses the same, and over many seeds both fencers win the toss.
    for seed in [0, 5, 17] {
        assert_eq!(recorded(&run(&[], SHORT, seed)), holders[seed as usize]);
    }
    assert!(holders.iter().any(|h| h == "left"), "{holders:?}");
    assert!(holders.iter().any(|h| h == "right"), "{holders:?}");
}
