//! `piste rules check` and `piste rules run` as the Python command calls them.

mod common;
use common::*;

use std::path::{Path, PathBuf};

use piste_rules::cli::{self, CliOutput};

struct Tmp(PathBuf);

impl Tmp {
    fn new(tag: &str) -> Tmp {
        let d = std::env::temp_dir().join(format!("piste-rules-cli-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        Tmp(d)
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

fn run_json(tmp: &Tmp, sport: &str, events: &str, sets: &[&str]) -> (serde_json::Value, CliOutput) {
    let ev = tmp.file("events.json", events);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let out = cli::run(
        &sport_path(sport),
        &ev,
        &sets,
        true,
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    (
        serde_json::from_str(&out.stdout).expect("one JSON object"),
        out,
    )
}

#[test]
fn run_prints_the_outcome_as_json() {
    let tmp = Tmp::new("json");
    let (v, _) = run_json(
        &tmp,
        "foil",
        r#"[{"step": 10, "event": "touch", "agent": "left"}]"#,
        &[],
    );
    assert_eq!(
        v,
        serde_json::json!({"state": "hit(left)", "winner": "left", "cause": "touch", "decided_step": 10,
            "end_step": 40, "rewards": {"left": 10.0, "right": -10.0}, "ignored": [],
            "score": {"left": 1, "right": 0}, "recorded": null, "outcome": "win"})
    );
    let keys: Vec<&str> = {
        let out = cli::run(
            &sport_path("foil"),
            &tmp.file("e.json", "[]"),
            &[],
            true,
            Some(common::vocabulary()),
        )
        .stdout;
        let order = [
            "\"state\"",
            "\"winner\"",
            "\"cause\"",
            "\"decided_step\"",
            "\"end_step\"",
            "\"rewards\"",
            "\"ignored\"",
            "\"score\"",
            "\"recorded\"",
            "\"outcome\"",
        ];
        let pos: Vec<usize> = order.iter().map(|k| out.find(k).unwrap()).collect();
        assert!(
            pos.windows(2).all(|w| w[0] < w[1]),
            "keys in the documented order: {out}"
        );
        order.to_vec()
    };
    assert_eq!(keys.len(), 10);
}

#[test]
fn run_reports_null_winners_events_after_the_end_and_overrides() {
    let tmp = Tmp::new("ignored");
    let (v, _) = run_json(
        &tmp,
        "foil",
        r#"[{"step": 10, "event": "touch", "agent": "left"}, {"step": 10, "event": "touch", "agent": "right"},
            {"step": 41, "event": "out", "agent": "right"}]"#,
        &[],
    );
    assert_eq!(v["winner"], serde_json::Value::Null);
    assert_eq!(v["cause"], "double");
    assert_eq!(
        v["ignored"],
        serde_json::json!([{"step": 41, "event": "out", "agent": "right"}])
    );
    let (v, _) = run_json(
        &tmp,
        "foil",
        "[]",
        &["time_limit=50", "timeout_reward = -2"],
    );
    assert_eq!(
        (
            v["state"].as_str(),
            v["decided_step"].as_u64(),
            v["end_step"].as_u64()
        ),
        (Some("timeout"), Some(50), Some(80))
    );
    assert_eq!(
        v["rewards"],
        serde_json::json!({"left": -2.0, "right": -2.0})
    );
    let (v, _) = run_json(
        &tmp,
        "foil",
        r#"[{"step": 3, "event": "out", "agent": "left"}]"#,
        &[],
    );
    assert_eq!(
        (
            v["state"].as_str(),
            v["cause"].as_str(),
            v["winner"].is_null()
        ),
        (Some("foul(left)"), Some("foul"), true)
    );
    assert_eq!(
        v["rewards"],
        serde_json::json!({"left": -5.0, "right": 5.0})
    );
    // Text output.
    let out = cli::run(
        &sport_path("foil"),
        &tmp.file(
            "t.json",
            r#"[{"step": 5, "event": "touch", "agent": "right"}]"#,
        ),
        &[],
        false,
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 0);
    assert!(
        out.stdout.contains("state: hit(right)") && out.stdout.contains("end_step: 35"),
        "{}",
        out.stdout
    );
}

#[test]
fn run_rejects_bad_input_with_clear_errors() {
    let tmp = Tmp::new("bad");
    let cases: &[(&str, &[&str], &str)] = &[
        ("[]", &["time_limt=5"], "did you mean `time_limit`"),
        ("[]", &["time_limit"], "expected NAME=VALUE"),
        ("[]", &["time_limit=abc"], "not a number"),
        ("[]", &["=5"], "name is empty"),
        ("[]", &["time_limit=nan"], "finite"),
        ("[]", &["time_limit=2.5"], "whole number"),
        (
            "[{\"step\": 1, \"event\": \"tuoch\", \"agent\": \"left\"}]",
            &[],
            "did you mean `touch`",
        ),
        (
            "[{\"step\": 1, \"event\": \"touch\", \"agent\": \"lefty\"}]",
            &[],
            "unknown agent `lefty`",
        ),
        (
            "[{\"step\": 0, \"event\": \"touch\", \"agent\": \"left\"}]",
            &[],
            "step 0 does not exist",
        ),
        (
            "[{\"step\": -3, \"event\": \"touch\", \"agent\": \"left\"}]",
            &[],
            "whole number",
        ),
        (
            "[{\"step\": 1.5, \"event\": \"touch\", \"agent\": \"left\"}]",
            &[],
            "whole number",
        ),
        (
            "[{\"step\": 5, \"event\": \"touch\", \"agent\": \"left\"}, {\"step\": 4, \"event\": \"out\", \"agent\": \"left\"}]",
            &[],
            "step order",
        ),
        (
            "[{\"step\": 99999999999, \"event\": \"touch\", \"agent\": \"left\"}]",
            &[],
            "beyond the longest run",
        ),
        (
            "[{\"step\": 1, \"event\": \"touch\"}]",
            &[],
            "missing \"agent\"",
        ),
        (
            "[{\"step\": 1, \"event\": \"touch\", \"agent\": \"left\", \"x\": 1}]",
            &[],
            "unknown field",
        ),
        ("[1, 2]", &[], "expected an object"),
        ("{\"step\": 1}", &[], "JSON array"),
        ("[{\"step\": 1,", &[], "not valid JSON"),
        ("", &[], "not valid JSON"),
    ];
    for (events, sets, want) in cases {
        let ev = tmp.file("e.json", events);
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let out = cli::run(
            &sport_path("foil"),
            &ev,
            &sets,
            true,
            Some(common::vocabulary()),
        );
        assert_eq!(out.code, 2, "{events} {sets:?}: {out:?}");
        assert!(
            out.stderr.contains(want),
            "{events} {sets:?}: want {want:?}, got {}",
            out.stderr
        );
        assert!(out.stdout.is_empty());
    }
    let out = cli::run(
        &sport_path("foil"),
        Path::new("/no/such/events.json"),
        &[],
        true,
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 2);
    let out = cli::run(
        Path::new("tests/fixtures/err/unknown_state.rules"),
        &tmp.file("e.json", "[]"),
        &[],
        true,
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 1);
    assert!(out.stderr.contains("did you mean `pending`?"));
}

#[test]
fn check_prints_a_summary_or_every_diagnostic() {
    let out = cli::check(&sport_path("foil"), Some(common::vocabulary()));
    assert_eq!(out.code, 0);
    for word in [
        "model: foil",
        "agents: left, right",
        "touch",
        "out",
        "clock",
        "hit(self)",
        "counter_window",
        "agent_near",
        "priority",
    ] {
        assert!(
            out.stdout.contains(word),
            "{word} missing from:\n{}",
            out.stdout
        );
    }
    let out = cli::check(
        Path::new("tests/fixtures/err/many_errors.rules"),
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 1);
    assert!(
        out.stderr.contains("the rule set has 14 errors"),
        "{}",
        out.stderr
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn a_run_without_an_end_stops_instead_of_spinning() {
    let tmp = Tmp::new("noend");
    let rules = tmp.file(
        "noend.rules",
        "agents a, b\nmodel foil\nevent touch = contact self.sword_tip -> opponent.hat\ninitial state idle { on touch -> won(self) }\n\
         terminal state won(self) { winner self  cause touch  reward self 1, opponent 0 }\n",
    );
    let out = cli::run(
        &rules,
        &tmp.file("e.json", "[]"),
        &[],
        true,
        Some(common::vocabulary()),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(
        (v["state"].as_str(), v["end_step"].is_null()),
        (Some("idle"), true)
    );
    let out = cli::run(
        &rules,
        &tmp.file("e.json", r#"[{"step": 7, "event": "touch", "agent": "b"}]"#),
        &[],
        true,
        Some(common::vocabulary()),
    );
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(
        (
            v["winner"].as_str(),
            v["end_step"].as_u64(),
            v["rewards"]["b"].as_f64()
        ),
        (Some("b"), Some(7), Some(1.0))
    );
}

#[test]
fn record_none_clears_the_record() {
    let tmp = Tmp::new("record-none");
    // foil_bout, where a double clears the record instead of giving it to the one who touched first.
    let variant = format!(
        "include \"{}\"\nstate pending(self) {{\n  on touch by opponent do stop window, score both, record none, on_guard -> fencing\n  on window do score self, record self, on_guard -> fencing\n}}\n",
        sport_path("foil_bout").display()
    );
    let rules = tmp.file("v.rules", &variant);
    let run = |events: &str| {
        let out = cli::run(
            &rules,
            &tmp.file("e.json", events),
            &[],
            true,
            Some(common::vocabulary()),
        );
        assert_eq!(out.code, 0, "{}", out.stderr);
        serde_json::from_str::<serde_json::Value>(&out.stdout).unwrap()
    };
    let single = r#"[{"step": 10, "event": "touch", "agent": "left"}]"#;
    assert_eq!(run(single)["recorded"], "left");
    // Then a double: right touches, left touches back within the window.
    let double = r#"[{"step": 10, "event": "touch", "agent": "left"},
        {"step": 60, "event": "touch", "agent": "right"}, {"step": 65, "event": "touch", "agent": "left"}]"#;
    let v = run(double);
    assert_eq!(v["recorded"], serde_json::Value::Null, "{v}");
    assert_eq!(
        v["score"],
        serde_json::json!({"left": 2, "right": 1}),
        "{v}"
    );
    // Negative control: the shipped bout records the fencer who touched first on a double.
    let out = cli::run(
        &sport_path("foil_bout"),
        &tmp.file("e.json", double),
        &[],
        true,
        Some(common::vocabulary()),
    );
    let v: serde_json::Value = serde_json::from_str(&out.stdout).unwrap();
    assert_eq!(v["recorded"], "right", "{v}");
}
