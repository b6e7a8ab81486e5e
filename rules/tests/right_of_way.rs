//! foil_right_of_way.rules on scripted boundary cases through `piste rules run`: a touch unanswered
//! wins priority, a double goes to its holder until it lapses, and going out loses it.

mod common;
use common::*;

use piste_rules::{Agent, ScriptRun};

fn run(events: &str) -> ScriptRun {
    run_with(events, &[])
}

/// `sets`: `--set` overrides (a short `time_limit` ends the bout while priority is still held).
fn run_with(events: &str, sets: &[&str]) -> ScriptRun {
    run_script_json(&sport_in_vocabulary("foil_right_of_way"), events, sets, 0)
}

fn touch(step: u32, who: &str) -> String {
    format!(r#"{{"step": {step}, "event": "touch", "agent": "{who}"}}"#)
}

fn score(v: &ScriptRun) -> (u32, u32) {
    (v.verdict.score[0], v.verdict.score[1])
}

#[test]
fn the_sport_checks_clean() {
    let report = piste_rules::check(&sport_path("foil_right_of_way"), Some(vocabulary()))
        .unwrap_or_else(|d| panic!("{d}"));
    assert!(report.warnings.warnings.is_empty(), "{}", report.warnings);
}

#[test]
fn an_unanswered_touch_scores_and_wins_priority() {
    // Touch at 10; the window of 30 steps runs out at 40: left scores and holds priority, still held
    // when the bout ends at 60; by 3600 it has lapsed.
    let v = run_with(&format!("[{}]", touch(10, "left")), &["time_limit=60"]);
    assert_eq!(score(&v), (1, 0), "{v}");
    assert_eq!(v.recorded, Some(Agent::Left), "{v}");
    let v = run(&format!("[{}]", touch(10, "left")));
    assert_eq!(v.recorded, None, "{v}");
}

#[test]
fn a_double_goes_to_the_holder_until_priority_lapses() {
    // Left scores at step 40 and holds priority until step 140 (100 steps).
    // A double at 60/65 (right first): left holds priority, so left scores alone.
    let v = run(&format!(
        "[{}, {}, {}]",
        touch(10, "left"),
        touch(60, "right"),
        touch(65, "left")
    ));
    assert_eq!(score(&v), (2, 0), "{v}");
    // Whoever touched first: left first at 60, right back at 65: still left's.
    let v = run(&format!(
        "[{}, {}, {}]",
        touch(10, "left"),
        touch(60, "left"),
        touch(65, "right")
    ));
    assert_eq!(score(&v), (2, 0), "{v}");
    // An answering touch on the lapse step (140) still finds it held: `priority` applies touches
    // before the lapse timer.
    for at in [139, 140] {
        let v = run(&format!(
            "[{}, {}, {}]",
            touch(10, "left"),
            touch(at - 5, "right"),
            touch(at, "left")
        ));
        assert_eq!(score(&v), (2, 0), "answer at {at}: {v}");
    }
    // One step later it has lapsed: both score.
    for at in [141, 160] {
        let v = run(&format!(
            "[{}, {}, {}]",
            touch(10, "left"),
            touch(at - 5, "right"),
            touch(at, "left")
        ));
        assert_eq!(score(&v), (2, 1), "answer at {at}: {v}");
        assert_eq!(v.recorded, None, "answer at {at}: {v}");
    }
}

#[test]
fn without_priority_a_double_scores_for_both_and_going_out_loses_it() {
    let v = run(&format!("[{}, {}]", touch(10, "right"), touch(20, "left")));
    assert_eq!(score(&v), (1, 1), "{v}");
    assert_eq!(v.recorded, None, "{v}");
    // Left wins priority at 40, then goes out at 50: right scores and nobody holds priority.
    let out = r#"{"step": 50, "event": "out", "agent": "left"}"#;
    let v = run(&format!("[{}, {out}]", touch(10, "left")));
    assert_eq!(score(&v), (1, 1), "{v}");
    assert_eq!(v.recorded, None, "{v}");
}
