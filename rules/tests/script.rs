//! `check` and `run_script_file`: what `piste rules check` and `piste rules run` compute, read as
//! typed values, and the `--json` object they print as serde writes it.

mod common;
use common::*;

use std::path::{Path, PathBuf};

use piste_rules::{Agent, Ending, EventProblem, EventsError, RulesError, ScriptError, ScriptRun};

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

fn run_file(rules: &Path, events: &Path, sets: &[&str]) -> Result<ScriptRun, ScriptError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    piste_rules::run_script_file(rules, events, &sets, Some(common::vocabulary()), 0)
}

fn run_ok(rules: &Path, events: &Path, sets: &[&str]) -> ScriptRun {
    run_file(rules, events, sets).unwrap_or_else(|e| panic!("{e}"))
}

/// The run's `--json` object, as `piste rules run --json` prints it.
fn json(run: &ScriptRun) -> serde_json::Value {
    serde_json::from_str(&serde_json::to_string(run).unwrap()).expect("one JSON object")
}

fn run_json(tmp: &Tmp, sport: &str, events: &str, sets: &[&str]) -> (serde_json::Value, ScriptRun) {
    let run = run_ok(&sport_path(sport), &tmp.file("events.json", events), sets);
    (json(&run), run)
}

#[test]
fn run_prints_the_outcome_as_json() {
    let tmp = Tmp::new("json");
    let (v, run) = run_json(
        &tmp,
        "foil",
        r#"[{"step": 10, "event": "touch", "agent": "left"}]"#,
        &[],
    );
    assert_eq!(
        v,
        serde_json::json!({"state": "hit(left)", "winner": "left", "cause": "touch", "decided_step": 10,
            "end_step": 40, "rewards": {"left": 10.0, "right": -10.0}, "ignored": [],
            "score": {"left": 1, "right": 0}, "recorded": null, "outcome": "win", "by": "left"})
    );
    // The typed values the object is written from.
    assert_eq!(
        (run.winner_name(), run.verdict.ending, run.verdict.score),
        (Some("left"), Some(Ending::Win(Agent::Left)), [1, 0])
    );
    let keys: Vec<&str> = {
        let out =
            serde_json::to_string(&run_ok(&sport_path("foil"), &tmp.file("e.json", "[]"), &[]))
                .unwrap();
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
            "\"by\"",
        ];
        let pos: Vec<usize> = order.iter().map(|k| out.find(k).unwrap()).collect();
        assert!(
            pos.windows(2).all(|w| w[0] < w[1]),
            "keys in the documented order: {out}"
        );
        order.to_vec()
    };
    assert_eq!(keys.len(), 11);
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
        (v["outcome"].as_str(), v["by"].as_str()),
        (Some("foul"), Some("left"))
    );
    assert_eq!(
        v["rewards"],
        serde_json::json!({"left": -5.0, "right": 5.0})
    );
    // Text output: the lines `piste rules run` prints.
    let run = run_ok(
        &sport_path("foil"),
        &tmp.file(
            "t.json",
            r#"[{"step": 5, "event": "touch", "agent": "right"}, {"step": 90, "event": "out", "agent": "left"}]"#,
        ),
        &[],
    );
    assert_eq!(
        run.to_string(),
        "state: hit(right)\noutcome: win by right\nwinner: right\ncause: touch\ndecided_step: 5\nend_step: 35\n\
         score: left 0, right 1\nrewards: left -10, right 10\n\
         ignored (after the episode's end): step 90 out left\n"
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
        let e = run_file(&sport_path("foil"), &ev, sets).expect_err(events);
        // A bad `--set` is a parameter error; anything else here, the events file's.
        match &e {
            ScriptError::Params(_) => assert!(!sets.is_empty(), "{events} {sets:?}: {e:?}"),
            ScriptError::Events { path, .. } => {
                assert!(sets.is_empty(), "{events} {sets:?}: {e:?}");
                assert_eq!(path, &ev);
            }
            ScriptError::Rules(_) | ScriptError::NonFinite(_) => {
                panic!("{events} {sets:?}: {e:?}")
            }
        }
        assert!(
            e.to_string().contains(want),
            "{events} {sets:?}: want {want:?}, got {e}"
        );
    }
    // The facts, not only the sentence.
    let e = run_file(
        &sport_path("foil"),
        &tmp.file("e.json", "[]"),
        &["time_limt=5"],
    );
    assert!(
        matches!(&e, Err(ScriptError::Params(RulesError::UnknownParam { name, suggestion }))
            if name == "time_limt" && suggestion.as_deref() == Some("time_limit")),
        "{e:?}"
    );
    let e = run_file(
        &sport_path("foil"),
        &tmp.file("e.json", r#"[{"step": 1, "event": "touch"}]"#),
        &[],
    );
    assert!(
        matches!(&e, Err(ScriptError::Events { source, .. }) if matches!(**source,
            EventsError::Event { index: 0, problem: EventProblem::Missing { field: "agent" } })),
        "{e:?}"
    );
    let e = run_file(&sport_path("foil"), Path::new("/no/such/events.json"), &[]);
    assert!(
        matches!(&e, Err(ScriptError::Events { source, .. }) if matches!(**source, EventsError::Read(_))),
        "{e:?}"
    );
    let e = run_file(
        Path::new("tests/fixtures/err/unknown_state.rules"),
        &tmp.file("e.json", "[]"),
        &[],
    );
    let Err(ScriptError::Rules(d)) = e else {
        panic!("{e:?}")
    };
    assert!(d.has_errors());
    assert!(d.to_string().contains("did you mean `pending`?"), "{d}");
}

#[test]
fn check_reports_a_summary_or_every_diagnostic() {
    let report = piste_rules::check(&sport_path("foil"), Some(common::vocabulary())).unwrap();
    assert!(report.warnings.warnings.is_empty(), "{}", report.warnings);
    assert_eq!(report.rules.model(), "foil");
    let summary = report.summary();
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
        assert!(summary.contains(word), "{word} missing from:\n{summary}");
    }
    let d = piste_rules::check(
        Path::new("tests/fixtures/err/many_errors.rules"),
        Some(common::vocabulary()),
    )
    .unwrap_err();
    assert_eq!(d.errors.len(), 14);
    assert!(d.to_string().contains("the rule set has 14 errors"), "{d}");
}

#[test]
fn a_run_without_an_end_stops_instead_of_spinning() {
    let tmp = Tmp::new("noend");
    let rules = tmp.file(
        "noend.rules",
        "agents a, b\nmodel foil\nevent touch = contact self.sword_tip -> opponent.hat\ninitial state idle { on touch -> won(self) }\n\
         terminal state won(self) { winner self  cause touch  reward self 1, opponent 0 }\n",
    );
    let run = run_ok(&rules, &tmp.file("e.json", "[]"), &[]);
    assert_eq!(
        (run.state.as_str(), run.verdict.end_step, run.verdict.done),
        ("idle", None, false)
    );
    assert!(
        run.verdict.step < 10,
        "stopped at step {}",
        run.verdict.step
    );
    assert!(
        run.to_string().ends_with(&format!(
            "the episode did not end (stopped at step {})\n",
            run.verdict.step
        )),
        "{run}"
    );
    let v = json(&run);
    assert_eq!(
        (v["state"].as_str(), v["end_step"].is_null()),
        (Some("idle"), true)
    );
    let run = run_ok(
        &rules,
        &tmp.file("e.json", r#"[{"step": 7, "event": "touch", "agent": "b"}]"#),
        &[],
    );
    assert_eq!(
        (
            run.winner_name(),
            run.verdict.end_step,
            run.verdict.match_reward
        ),
        (Some("b"), Some(7), [0.0, 1.0])
    );
    assert_eq!(json(&run)["rewards"]["b"].as_f64(), Some(1.0));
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
    let run = |events: &str| run_ok(&rules, &tmp.file("e.json", events), &[]);
    let single = r#"[{"step": 10, "event": "touch", "agent": "left"}]"#;
    assert_eq!(run(single).recorded, Some(Agent::Left));
    assert_eq!(json(&run(single))["recorded"], "left");
    // Then a double: right touches, left touches back within the window.
    let double = r#"[{"step": 10, "event": "touch", "agent": "left"},
        {"step": 60, "event": "touch", "agent": "right"}, {"step": 65, "event": "touch", "agent": "left"}]"#;
    let r = run(double);
    assert_eq!((r.recorded, r.verdict.score), (None, [2, 1]), "{r}");
    assert_eq!(json(&r)["recorded"], serde_json::Value::Null);
    // Negative control: the shipped bout records the fencer who touched first on a double.
    let r = run_ok(&sport_path("foil_bout"), &tmp.file("e.json", double), &[]);
    assert_eq!(r.recorded, Some(Agent::Right), "{r}");
}

/// A match reward or a variable that becomes infinite stops `piste rules run` with the error the
/// engine gives, never a printed `inf` or `null` and a success.
#[test]
fn a_non_finite_match_reward_or_variable_fails_the_run() {
    let tmp = Tmp::new("nonfinite");
    let head = "agents left, right\nmodel foil\nparam big = 1e308\nevent ev = when step >= 3\npriority ev\n";
    let reward = tmp.file(
        "reward.rules",
        &format!(
            "{head}initial state idle {{ on ev -> done }}\n\
             terminal state done {{ winner none  cause c  outcome draw  reward both big * big }}\n"
        ),
    );
    let events = tmp.file("none.json", "[]");
    let e = run_file(&reward, &events, &[]).expect_err("an infinite match reward");
    let msg = e.to_string();
    assert!(matches!(e, ScriptError::NonFinite(_)), "{msg}");
    assert!(
        msg.contains("the match reward of state `done` is inf for left at step 3"),
        "{msg}"
    );
    // Finite, the same file runs.
    let run = run_ok(&reward, &events, &["big=2"]);
    assert_eq!(run.verdict.match_reward, [4.0, 4.0]);

    let counter = tmp.file(
        "counter.rules",
        &format!(
            "{head}var c(self) = 0\n\
             initial state idle {{ on ev -> done  when step >= 1 do add c(both) big * 10 }}\n\
             terminal state done {{ winner none  cause c  outcome draw  reward both 0 }}\n"
        ),
    );
    let e = run_file(&counter, &events, &[]).expect_err("a counter pushed to infinity");
    assert!(
        e.to_string()
            .contains("variable `c` became inf for left at step 1"),
        "{e}"
    );
}
