//! `piste rules check` and `piste rules run`, as functions that return their text and exit code (the
//! Python `piste` command calls them through the native module and prints).
//!
//! Exit codes: 0 success; 1 the rule file has errors; 2 a usage error (a bad `--set`, an unknown
//! parameter, an unreadable or malformed events file).

use std::fmt::Write as _;
use std::path::Path;

use serde_json::Value;

use crate::agent::Agent;
use crate::limits::{MAX_EVENTS_FILE_BYTES, MAX_RUN_STEPS};
use crate::params::parse_set;
use crate::referee::{Event, Referee};
use crate::ruleset::{EventKind, RuleSet};
use crate::suggest::closest;
use crate::vocabulary::Vocabulary;

/// What a command printed and how it exited.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CliOutput {
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
    /// Exit code.
    pub code: i32,
}

impl CliOutput {
    fn fail(code: i32, stderr: String) -> CliOutput {
        CliOutput {
            stdout: String::new(),
            stderr,
            code,
        }
    }
}

/// `piste rules check FILE`: the summary and exit 0, or every diagnostic and exit 1. With a
/// vocabulary (the engine's), the model's part names and contacts are checked too.
pub fn check(path: &Path, vocab: Option<&Vocabulary>) -> CliOutput {
    match load(path, vocab) {
        Ok(rules) => {
            let warnings = rules.warnings();
            let stderr = if warnings.warnings.is_empty() {
                String::new()
            } else {
                warnings.to_string()
            };
            CliOutput {
                stdout: rules.summary(),
                stderr,
                code: 0,
            }
        }
        Err(d) => CliOutput::fail(1, d.to_string()),
    }
}

fn load(path: &Path, vocab: Option<&Vocabulary>) -> Result<RuleSet, crate::Diagnostics> {
    match vocab {
        Some(v) => RuleSet::from_file_in(path, v),
        None => RuleSet::from_file(path),
    }
}

/// One scripted event.
#[derive(Debug, Clone)]
struct Scripted {
    step: u32,
    event_name: String,
    agent_name: String,
    event: Event,
}

/// `piste rules run FILE --events EVENTS.json [--set NAME=VALUE ...] [--json]`: runs the referee
/// alone on the scripted events until the episode ends, and prints the outcome.
pub fn run(
    path: &Path,
    events_json: &Path,
    sets: &[String],
    json: bool,
    vocab: Option<&Vocabulary>,
) -> CliOutput {
    run_seeded(path, events_json, sets, json, vocab, 0)
}

/// `run` with `--seed SEED`: the referee's draws (`random()`, `coin()`) are those of episode 0 of
/// env 0 of a match under that seed (`piste simulate --seed SEED` draws the same).
pub fn run_seeded(
    path: &Path,
    events_json: &Path,
    sets: &[String],
    json: bool,
    vocab: Option<&Vocabulary>,
    seed: u64,
) -> CliOutput {
    let rules = match load(path, vocab) {
        Ok(r) => r,
        Err(d) => return CliOutput::fail(1, d.to_string()),
    };
    let mut overrides = Vec::new();
    for s in sets {
        match parse_set(s) {
            Ok(o) => overrides.push(o),
            Err(e) => return CliOutput::fail(2, format!("error: {e}\n")),
        }
    }
    let params = match rules.resolve_params(&overrides) {
        Ok(p) => p,
        Err(e) => return CliOutput::fail(2, format!("error: {e}\n")),
    };
    let script = match read_events(&rules, events_json) {
        Ok(s) => s,
        Err(msg) => {
            return CliOutput::fail(2, format!("error: {}: {msg}\n", events_json.display()));
        }
    };

    let mut referee = Referee::new(&rules, &params);
    referee.seed_draws(crate::draw_key(seed, 0, 0));
    referee.reset();
    // Without events, only timers, `when` rules and conditions on the clock can still change the
    // match; when none of them can, the run stops instead of stepping to the cap.
    let clock_conditions = rules
        .events()
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Condition(c) if !c.uses_measure()));
    let last_event = script.last().map_or(0, |e| e.step);
    let cap = last_event.saturating_add(MAX_RUN_STEPS);
    let mut next = 0usize;
    let mut buf: Vec<Event> = Vec::new();
    let mut verdict = referee.verdict();
    while !verdict.done && verdict.step < cap {
        let step = verdict.step + 1;
        buf.clear();
        while next < script.len() && script[next].step == step {
            buf.push(script[next].event);
            next += 1;
        }
        verdict = referee.step(&buf, None);
        if !verdict.decided
            && next >= script.len()
            && !clock_conditions
            && quiescent(&rules, &referee)
        {
            break;
        }
    }
    let ignored: Vec<&Scripted> = script[next..].iter().collect();

    let [left, right] = rules.agent_names();
    let state = rules.state_name(verdict.state);
    let winner = verdict.winner.map(|a| rules.agent_names()[a.index()]);
    let cause = verdict.cause.map(|c| rules.cause_name(c));
    let mut out = String::new();
    if json {
        let report = RunReport {
            state,
            winner,
            cause,
            decided_step: verdict.decided_step,
            end_step: verdict.end_step,
            rewards: Sides::new([left, right], verdict.match_reward.map(finite)),
            ignored: ignored
                .iter()
                .map(|e| Ignored {
                    step: e.step,
                    event: &e.event_name,
                    agent: &e.agent_name,
                })
                .collect(),
            score: Sides::new([left, right], verdict.score),
            recorded: referee.recorded().map(|a| rules.agent_names()[a.index()]),
            outcome: verdict.ending.map(|e| e.kind()),
            vars: (!rules.vars().is_empty()).then_some(VarReport {
                names: [left, right],
                rules: &rules,
                referee: &referee,
            }),
        };
        let text =
            serde_json::to_string(&report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
        let _ = writeln!(out, "{text}");
    } else {
        let _ = writeln!(out, "state: {state}");
        let _ = writeln!(out, "winner: {}", winner.unwrap_or("none"));
        let _ = writeln!(out, "cause: {}", cause.unwrap_or("none"));
        let _ = writeln!(
            out,
            "decided_step: {}",
            verdict
                .decided_step
                .map_or("none".to_string(), |s| s.to_string())
        );
        let _ = writeln!(
            out,
            "end_step: {}",
            verdict
                .end_step
                .map_or("none".to_string(), |s| s.to_string())
        );
        let _ = writeln!(
            out,
            "score: {} {}, {} {}",
            left, verdict.score[0], right, verdict.score[1]
        );
        for (i, v) in rules.vars().iter().enumerate() {
            let show = |a: Agent| {
                let x = referee.var(a, i);
                if v.flag {
                    (x != 0.0).to_string()
                } else {
                    x.to_string()
                }
            };
            let _ = writeln!(
                out,
                "{}: {left} {}, {right} {}",
                v.name,
                show(Agent::Left),
                show(Agent::Right)
            );
        }
        let _ = writeln!(
            out,
            "rewards: {left} {}, {right} {}",
            verdict.match_reward[0], verdict.match_reward[1]
        );
        if !verdict.done {
            let _ = writeln!(
                out,
                "the episode did not end (stopped at step {})",
                verdict.step
            );
        }
        for e in &ignored {
            let _ = writeln!(
                out,
                "ignored (after the episode's end): step {} {} {}",
                e.step, e.event_name, e.agent_name
            );
        }
    }
    CliOutput {
        stdout: out,
        stderr: String::new(),
        code: 0,
    }
}

/// What `piste rules run --json` prints: the final verdict, in the documented key order.
#[derive(Debug, serde::Serialize)]
pub struct RunReport<'a> {
    pub state: &'a str,
    pub winner: Option<&'a str>,
    pub cause: Option<&'a str>,
    pub decided_step: Option<u32>,
    pub end_step: Option<u32>,
    /// Each fencer's match reward (`null` where it is not a finite number).
    pub rewards: Sides<'a, Option<f64>>,
    /// Scripted events after the episode's end.
    pub ignored: Vec<Ignored<'a>>,
    /// Touches scored, per fencer.
    pub score: Sides<'a, u32>,
    /// The fencer last recorded by `record`, if any.
    pub recorded: Option<&'a str>,
    /// The declared outcome's kind (`win`, `draw`, `foul`, `timeout`), once decided.
    pub outcome: Option<&'static str>,
    /// The per-fencer variables (`var`, `flag`): `{"cards": {"left": 1, "right": 0}}`; left out
    /// for a file that declares none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vars: Option<VarReport<'a>>,
}

/// The per-fencer variables at the end of a run, by name: counters as numbers, flags as truth
/// values.
pub struct VarReport<'a> {
    names: [&'a str; 2],
    rules: &'a RuleSet,
    referee: &'a Referee,
}

impl std::fmt::Debug for VarReport<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VarReport").finish_non_exhaustive()
    }
}

impl serde::Serialize for VarReport<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let vars = self.rules.vars();
        let mut m = s.serialize_map(Some(vars.len()))?;
        for (i, v) in vars.iter().enumerate() {
            let x = [Agent::Left, Agent::Right].map(|a| self.referee.var(a, i));
            if v.flag {
                m.serialize_entry(&v.name, &Sides::new(self.names, x.map(|x| x != 0.0)))?;
            } else {
                m.serialize_entry(&v.name, &Sides::new(self.names, x.map(counter_json)))?;
            }
        }
        m.end()
    }
}

/// One value per fencer, keyed by the fencers' names (left's first).
#[derive(Debug)]
pub struct Sides<'a, T> {
    names: [&'a str; 2],
    values: [T; 2],
}

impl<'a, T> Sides<'a, T> {
    fn new(names: [&'a str; 2], values: [T; 2]) -> Self {
        Sides { names, values }
    }
}

impl<T: serde::Serialize> serde::Serialize for Sides<'_, T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(2))?;
        for (k, v) in self.names.iter().zip(&self.values) {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// A scripted event that came after the episode's end.
#[derive(Debug, serde::Serialize)]
pub struct Ignored<'a> {
    pub step: u32,
    pub event: &'a str,
    pub agent: &'a str,
}

/// A counter's value: a whole number as an integer (`2`, not `2.0`), `null` where not finite.
fn counter_json(v: f64) -> Value {
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        Value::from(v as i64)
    } else {
        finite(v).map_or(Value::Null, Value::from)
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Whether nothing but an event could still change the match: no timer runs and the current state
/// has no `when` rule.
fn quiescent(rules: &RuleSet, referee: &Referee) -> bool {
    let c = &rules.c;
    let st = &c.states[c.instances[usize::from(referee.verdict().state.0)].decl];
    !referee.timers_running() && st.rules.iter().all(|r| r.when.is_none())
}

/// What is wrong with an events file (`piste rules run --events`).
#[derive(Debug, thiserror::Error)]
pub enum EventsError {
    #[error("cannot read it: {0}")]
    Read(#[from] std::io::Error),
    #[error("it is larger than the {max} bytes an events file may have")]
    TooLarge { max: u64 },
    #[error("not valid JSON: {0}")]
    Json(#[source] serde_json::Error),
    #[error(
        "expected a JSON array of events, e.g. [{{\"step\": 12, \"event\": \"touch\", \"agent\": \"left\"}}]"
    )]
    NotAnArray,
    /// The event at `index` (from 0) of the array.
    #[error("event {} (index {index}): {problem}", index + 1)]
    Event { index: usize, problem: EventProblem },
}

/// What is wrong with one scripted event.
#[derive(Debug, thiserror::Error)]
pub enum EventProblem {
    #[error("expected an object with \"step\", \"event\" and \"agent\"")]
    NotAnObject,
    #[error("unknown field `{field}` (the fields are \"step\", \"event\", \"agent\")")]
    UnknownField { field: String },
    #[error("step 0 does not exist; the first step after a reset is step 1")]
    StepZero,
    #[error("step {step} is beyond the longest run, {max} steps")]
    StepBeyond { step: u64, max: u32 },
    /// `found` is the JSON value given, as written.
    #[error("\"step\" must be a whole number from 1, got {found}")]
    StepNotWhole { found: String },
    #[error("missing \"{field}\"")]
    Missing { field: &'static str },
    /// `field` holds a JSON value (`found`, as written) where a name is needed.
    #[error("\"{field}\" must be {expected}, got {found}")]
    NotAName {
        field: &'static str,
        expected: &'static str,
        found: String,
    },
    /// An event the rules do not declare; `known` lists those they do.
    #[error("unknown event `{name}`{}", suggestion.as_ref().map(|s| format!("; did you mean `{s}`?")).unwrap_or_else(|| format!("; the events are {}", known.join(", "))))]
    UnknownEvent {
        name: String,
        suggestion: Option<String>,
        known: Vec<String>,
    },
    #[error("unknown agent `{name}` (the agents are `{}` and `{}`){}", agents[0], agents[1], suggestion.as_ref().map(|s| format!("; did you mean `{s}`?")).unwrap_or_default())]
    UnknownAgent {
        name: String,
        agents: [String; 2],
        suggestion: Option<String>,
    },
    #[error("step {step} comes after step {previous}; list events in step order")]
    OutOfOrder { step: u32, previous: u32 },
}

/// Reads and checks EVENTS.json: an array of `{"step": N, "event": NAME, "agent": NAME}`, steps from
/// 1 and never decreasing.
fn read_events(rules: &RuleSet, path: &Path) -> Result<Vec<Scripted>, EventsError> {
    use EventProblem as P;
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(MAX_EVENTS_FILE_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_EVENTS_FILE_BYTES {
        return Err(EventsError::TooLarge {
            max: MAX_EVENTS_FILE_BYTES,
        });
    }
    let value: Value = serde_json::from_slice(&bytes).map_err(EventsError::Json)?;
    let Value::Array(items) = value else {
        return Err(EventsError::NotAnArray);
    };
    let event_names: Vec<&str> = rules.events().iter().map(|e| e.name.as_str()).collect();
    let mut out: Vec<Scripted> = Vec::with_capacity(items.len());
    for (index, item) in items.iter().enumerate() {
        let err = |problem| EventsError::Event { index, problem };
        let Value::Object(obj) = item else {
            return Err(err(P::NotAnObject));
        };
        for k in obj.keys() {
            if !matches!(k.as_str(), "step" | "event" | "agent") {
                return Err(err(P::UnknownField { field: k.clone() }));
            }
        }
        let step = match obj.get("step") {
            Some(Value::Number(n)) => match n.as_u64() {
                Some(0) => return Err(err(P::StepZero)),
                Some(s) if s <= u64::from(MAX_RUN_STEPS) => s as u32,
                Some(s) => {
                    return Err(err(P::StepBeyond {
                        step: s,
                        max: MAX_RUN_STEPS,
                    }));
                }
                None => {
                    return Err(err(P::StepNotWhole {
                        found: n.to_string(),
                    }));
                }
            },
            Some(other) => {
                return Err(err(P::StepNotWhole {
                    found: other.to_string(),
                }));
            }
            None => return Err(err(P::Missing { field: "step" })),
        };
        let name = |field: &'static str, expected: &'static str| match obj.get(field) {
            Some(Value::String(s)) => Ok(s.clone()),
            Some(other) => Err(err(P::NotAName {
                field,
                expected,
                found: other.to_string(),
            })),
            None => Err(err(P::Missing { field })),
        };
        let event_name = name("event", "an event's name")?;
        let agent_name = name("agent", "a fencer's name")?;
        let Some(event) = rules.event_by_name(&event_name) else {
            return Err(err(P::UnknownEvent {
                suggestion: closest(&event_name, event_names.iter().copied()).map(str::to_string),
                name: event_name,
                known: event_names.iter().map(|s| s.to_string()).collect(),
            }));
        };
        let Some(agent) = rules.agent_by_name(&agent_name) else {
            let [l, r] = rules.agent_names();
            return Err(err(P::UnknownAgent {
                suggestion: closest(&agent_name, [l, r]).map(str::to_string),
                name: agent_name,
                agents: [l.to_string(), r.to_string()],
            }));
        };
        if let Some(prev) = out.last()
            && step < prev.step
        {
            return Err(err(P::OutOfOrder {
                step,
                previous: prev.step,
            }));
        }
        out.push(Scripted {
            step,
            event_name,
            agent_name,
            event: Event { event, agent },
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{EventProblem as P, EventsError};

    // The variants replaced sentences users and the tests read: their text must not move.
    #[test]
    fn events_errors_print_the_sentences_they_replaced() {
        let cases = [
            (
                EventsError::Event {
                    index: 2,
                    problem: P::Missing { field: "agent" },
                },
                "event 3 (index 2): missing \"agent\"",
            ),
            (
                EventsError::Event {
                    index: 0,
                    problem: P::UnknownEvent {
                        name: "tuch".into(),
                        suggestion: Some("touch".into()),
                        known: vec!["touch".into()],
                    },
                },
                "event 1 (index 0): unknown event `tuch`; did you mean `touch`?",
            ),
            (
                EventsError::Event {
                    index: 0,
                    problem: P::UnknownEvent {
                        name: "zzz".into(),
                        suggestion: None,
                        known: vec!["touch".into(), "parry".into()],
                    },
                },
                "event 1 (index 0): unknown event `zzz`; the events are touch, parry",
            ),
            (
                EventsError::Event {
                    index: 1,
                    problem: P::UnknownAgent {
                        name: "lft".into(),
                        agents: ["left".into(), "right".into()],
                        suggestion: Some("left".into()),
                    },
                },
                "event 2 (index 1): unknown agent `lft` (the agents are `left` and `right`); did you mean `left`?",
            ),
            (
                EventsError::Event {
                    index: 0,
                    problem: P::NotAName {
                        field: "event",
                        expected: "an event's name",
                        found: "3".into(),
                    },
                },
                "event 1 (index 0): \"event\" must be an event's name, got 3",
            ),
            (
                EventsError::NotAnArray,
                "expected a JSON array of events, e.g. [{\"step\": 12, \"event\": \"touch\", \"agent\": \"left\"}]",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
        }
    }
}
