//! foil_right_of_way.rules on scripted boundary cases through `piste rules run`: a touch unanswered
//! wins priority, a double goes to its holder until it lapses, and going out loses it.

mod common;
use common::*;

use piste_rules::cli;

fn run(events: &str) -> serde_json::Value {
    run_with(events, &[])
}

/// `sets`: `--set` overrides (a short `time_limit` ends the bout while priority is still held).
fn run_with(events: &str, sets: &[&str]) -> serde_json::Value {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let dir =
        std::env::temp_dir().join(format!("piste-row-{}-{}", std::process::id(), events.len()));
    std::fs::create_dir_all(&dir).unwrap();
    let ev = dir.join("e.json");
    std::fs::write(&ev, events).unwrap();
    let out = cli::run(
        &sport_path("foil_right_of_way"),
        &ev,
        &sets,
        true,
        Some(vocabulary()),
    );
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(out.code, 0, "{}", out.stderr);
    serde_json::from_str(&out.stdout).unwrap()
}

fn touch(step: u32, who: &str) -> String {
    format!(r#"{{"step": {step}, "event": "touch", "agent": "{who}"}}"#)
}

fn score(v: &serde_json::Value) -> (u64, u64) {
    (
        v["score"]["left"].as_u64().unwrap(),
        v["score"]["right"].as_u64().unwrap(),
    )
}

#[test]
fn the_sport_checks_clean() {
    let out = cli::check(&sport_path("foil_right_of_way"), Some(vocabulary()));
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stderr.is_empty(), "{}", out.stderr);
}

#[test]
fn an_unanswered_touch_scores_and_wins_priority() {
    // Touch at 10; the window of 30 steps runs out at 40: left scores and holds priority, still held
    // when the bout ends at 60; by 3600 it has lapsed.
    let v = run_with(&format!("[{}]", touch(10, "left")), &["time_limit=60"]);
    assert_eq!(score(&v), (1, 0), "{v}");
    assert_eq!(v["recorded"], "left", "{v}");
    let v = run(&format!("[{}]", touch(10, "left")));
    assert_eq!(v["recorded"], serde_json::Value::Null, "{v}");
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
        assert_eq!(
            v["recorded"],
            serde_json::Value::Null,
            "answer at {at}: {v}"
        );
    }
}

#[test]
fn without_priority_a_double_scores_for_both_and_going_out_loses_it() {
    let v = run(&format!("[{}, {}]", touch(10, "right"), touch(20, "left")));
    assert_eq!(score(&v), (1, 1), "{v}");
    assert_eq!(v["recorded"], serde_json::Value::Null, "{v}");
    // Left wins priority at 40, then goes out at 50: right scores and nobody holds priority.
    let out = r#"{"step": 50, "event": "out", "agent": "left"}"#;
    let v = run(&format!("[{}, {out}]", touch(10, "left")));
    assert_eq!(score(&v), (1, 1), "{v}");
    assert_eq!(v["recorded"], serde_json::Value::Null, "{v}");
}
