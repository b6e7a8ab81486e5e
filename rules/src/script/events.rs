//! A script of events, as `piste rules run --events EVENTS.json` reads it: which event fires for
//! which fencer at which step, checked against a rule set.

use std::path::Path;

use serde_json::Value;

use crate::limits::{MAX_EVENTS_FILE_BYTES, MAX_RUN_STEPS};
use crate::referee::Event;
use crate::ruleset::RuleSet;
use crate::suggest::closest;

/// One scripted event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptedEvent {
    /// The step it fires at (from 1).
    pub step: u32,
    /// The event's name, as the script writes it.
    pub event_name: String,
    /// The fencer's name, as the script writes it.
    pub agent_name: String,
    /// The event and fencer, resolved against the rules.
    pub event: Event,
}

/// Scripted events in step order, each naming an event and a fencer of one rule set.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Script {
    events: Vec<ScriptedEvent>,
}

impl Script {
    /// Reads and checks an events file: a JSON array of `{"step": N, "event": NAME, "agent": NAME}`
    /// (with `"substep": K` where it matters when within the step the event happened), steps from 1
    /// and never decreasing, of at most `MAX_EVENTS_FILE_BYTES` bytes.
    pub fn read(rules: &RuleSet, path: &Path) -> Result<Script, EventsError> {
        use std::io::Read;
        let f = std::fs::File::open(path)?;
        let mut bytes = Vec::new();
        f.take(MAX_EVENTS_FILE_BYTES + 1).read_to_end(&mut bytes)?;
        Script::from_json(rules, &bytes)
    }

    /// `read`, of the file's bytes.
    pub fn from_json(rules: &RuleSet, bytes: &[u8]) -> Result<Script, EventsError> {
        if bytes.len() as u64 > MAX_EVENTS_FILE_BYTES {
            return Err(EventsError::TooLarge {
                max: MAX_EVENTS_FILE_BYTES,
            });
        }
        let value: Value = serde_json::from_slice(bytes).map_err(EventsError::Json)?;
        parse(rules, value).map(|events| Script { events })
    }

    /// The events, in step order.
    pub fn events(&self) -> &[ScriptedEvent] {
        &self.events
    }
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
    #[error(
        "unknown field `{field}` (the fields are \"step\", \"event\", \"agent\" and \"substep\")"
    )]
    UnknownField { field: String },
    /// `"substep"`, when within its step the event happened, must be a whole number below 254.
    #[error("\"substep\" must be a whole number from 0 to {max}, got {found}")]
    SubstepNotWhole { found: String, max: u8 },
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

/// The events of a parsed events file, each checked against the rules.
fn parse(rules: &RuleSet, value: Value) -> Result<Vec<ScriptedEvent>, EventsError> {
    use EventProblem as P;
    let Value::Array(items) = value else {
        return Err(EventsError::NotAnArray);
    };
    let event_names: Vec<&str> = rules.events().iter().map(|e| e.name.as_str()).collect();
    let mut out: Vec<ScriptedEvent> = Vec::with_capacity(items.len());
    for (index, item) in items.iter().enumerate() {
        let err = |problem| EventsError::Event { index, problem };
        let Value::Object(obj) = item else {
            return Err(err(P::NotAnObject));
        };
        for k in obj.keys() {
            if !matches!(k.as_str(), "step" | "event" | "agent" | "substep") {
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
        let agent_name = name("agent", "a player's name")?;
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
        // When within its step it happened (a physics substep, from 0), for `first(...)`; without
        // it, the event belongs to the whole step and ties with any other such.
        let substep = match obj.get("substep") {
            None => Event::END_OF_STEP,
            Some(Value::Number(n))
                if n.as_u64()
                    .is_some_and(|k| k < u64::from(Event::END_OF_STEP)) =>
            {
                n.as_u64().unwrap_or(0) as u8
            }
            Some(other) => {
                return Err(err(P::SubstepNotWhole {
                    found: other.to_string(),
                    max: Event::END_OF_STEP - 1,
                }));
            }
        };
        if let Some(prev) = out.last()
            && step < prev.step
        {
            return Err(err(P::OutOfOrder {
                step,
                previous: prev.step,
            }));
        }
        out.push(ScriptedEvent {
            step,
            event_name,
            agent_name,
            event: Event {
                event,
                agent,
                substep,
            },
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
