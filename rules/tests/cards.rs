//! foil_cards.rules on scripted boundary cases through `piste rules run`: a first card warns, later
//! ones give the opponent a touch, and level scores at the time limit start a sudden-death minute
//! whose priority a seeded coin gives.

mod common;
use common::*;

use piste_rules::cli;

/// Runs the sport on `events` with `--set` overrides under `seed`; the JSON report.
fn run(events: &[(u32, &str, &str)], sets: &[&str], seed: u64) -> serde_json::Value {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let body: Vec<String> = events
        .iter()
        .map(|(s, e, a)| format!(r#"{{"step": {s}, "event": "{e}", "agent": "{a}"}}"#))
        .collect();
    let dir = std::env::temp_dir().join(format!(
        "piste-cards-{}-{}",
        std::process::id(),
        std::thread::current()
            .name()
            .unwrap_or("t")
            .replace(':', "_")
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let ev = dir.join("e.json");
    std::fs::write(&ev, format!("[{}]", body.join(", "))).unwrap();
    let out = cli::run_seeded(
        &sport_path("foil_cards"),
        &ev,
        &sets,
        true,
        Some(vocabulary()),
        seed,
    );
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(out.code, 0, "{}", out.stderr);
    serde_json::from_str(&out.stdout).unwrap()
}

fn pair(v: &serde_json::Value, key: &str) -> (u64, u64) {
    let x = if key == "score" {
        &v["score"]
    } else {
        &v["vars"][key]
    };
    (x["left"].as_u64().unwrap(), x["right"].as_u64().unwrap())
}

/// A short bout: time runs out at step 100, the overtime at 150.
const SHORT: &[&str] = &["time_limit=100", "overtime_steps=50"];

#[test]
fn the_sport_checks_clean() {
    let out = cli::check(&sport_path("foil_cards"), Some(vocabulary()));
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert!(out.stderr.is_empty(), "{}", out.stderr);
    assert!(out.stdout.contains("var cards(self) = 0"), "{}", out.stdout);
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
    assert_eq!(v["state"], "won_on_time(right)", "{v}");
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
    let holder = v["recorded"].as_str().unwrap().to_string();
    assert_eq!(v["state"], format!("won_on_priority({holder})"), "{v}");
    assert_eq!(v["winner"], holder.as_str(), "{v}");
    assert_eq!(
        (v["decided_step"].as_u64(), v["outcome"].as_str()),
        (Some(150), Some("win"))
    );
}

#[test]
fn a_touch_that_scores_alone_in_the_overtime_wins_and_a_double_decides_nothing() {
    // Right touches at 120; the window runs out at 150, the overtime's last step: right wins there.
    let v = run(&[(120, "touch", "right")], SHORT, 0);
    assert_eq!(v["state"], "won_in_overtime(right)", "{v}");
    assert_eq!(
        (v["decided_step"].as_u64(), pair(&v, "score")),
        (Some(150), (0, 1))
    );
    // A touch on the overtime's last step still counts (touches come before the timer) ...
    let v = run(&[(150, "touch", "left")], SHORT, 0);
    assert_eq!(
        (v["state"].as_str(), v["decided_step"].as_u64()),
        (Some("won_in_overtime(left)"), Some(180))
    );
    // ... one a step later comes after the end.
    let v = run(&[(151, "touch", "left")], SHORT, 0);
    assert_eq!(v["ignored"].as_array().unwrap().len(), 1, "{v}");
    // A double: back on guard, nothing scored; the minute runs out and priority decides.
    let v = run(&[(120, "touch", "right"), (130, "touch", "left")], SHORT, 0);
    let holder = v["recorded"].as_str().unwrap().to_string();
    assert_eq!(v["state"], format!("won_on_priority({holder})"), "{v}");
    assert_eq!(pair(&v, "score"), (0, 0), "{v}");
}

#[test]
fn a_penalty_touch_in_the_overtime_wins_for_the_opponent() {
    let v = run(&[(10, "out", "left"), (110, "out", "left")], SHORT, 0);
    assert_eq!(v["state"], "won_in_overtime(right)", "{v}");
    assert_eq!(
        (pair(&v, "cards"), v["decided_step"].as_u64()),
        ((2, 0), Some(110))
    );
    // The first card of the overtime only warns.
    let v = run(&[(110, "out", "left")], SHORT, 0);
    assert_eq!(
        (pair(&v, "cards"), v["decided_step"].as_u64()),
        ((1, 0), Some(150))
    );
}

#[test]
fn a_touch_pending_at_the_time_limit_resolves_before_any_overtime() {
    // Left touches at 90; the window runs out at 120, after the time limit: left wins on time.
    let v = run(&[(90, "touch", "left")], SHORT, 0);
    assert_eq!(v["state"], "won_on_time(left)", "{v}");
    assert_eq!(v["decided_step"].as_u64(), Some(120), "{v}");
}

#[test]
fn the_coin_follows_the_seed() {
    let holders: Vec<String> = (0..24)
        .map(|seed| {
            run(&[], SHORT, seed)["recorded"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    // The same seed tosses the same, and over many seeds both fencers win the toss.
    for seed in [0, 5, 17] {
        assert_eq!(
            run(&[], SHORT, seed)["recorded"],
            holders[seed as usize].as_str()
        );
    }
    assert!(holders.iter().any(|h| h == "left"), "{holders:?}");
    assert!(holders.iter().any(|h| h == "right"), "{holders:?}");
}
