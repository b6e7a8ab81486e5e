//! A script run for a reader: the text `piste rules run` prints (`Display`) and the object of its
//! `--json` (serde), with the keys in their documented order.

use std::fmt;

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};
use serde_json::Value;

use super::run::ScriptRun;
use crate::outcome::{Ending, Fouler};

impl ScriptRun {
    /// Who the outcome is by: the winner of a win, the fouler of a foul (`both` for both); none for
    /// a draw, a timeout or an undecided match.
    pub fn outcome_by(&self) -> Option<&str> {
        match self.verdict.ending? {
            Ending::Win(a) | Ending::Foul(Fouler::One(a)) => Some(self.name(a)),
            Ending::Foul(Fouler::Both) => Some("both"),
            Ending::Draw | Ending::Timeout => None,
        }
    }
}

impl fmt::Display for ScriptRun {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = &self.verdict;
        let [left, right] = &self.agents;
        let or_none = |s: Option<u32>| s.map_or("none".to_string(), |s| s.to_string());
        writeln!(f, "state: {}", self.state)?;
        match (self.verdict.ending.map(|e| e.kind()), self.outcome_by()) {
            (Some(kind), Some(by)) => writeln!(f, "outcome: {kind} by {by}")?,
            (Some(kind), None) => writeln!(f, "outcome: {kind}")?,
            (None, _) => writeln!(f, "outcome: none (undecided)")?,
        }
        writeln!(f, "winner: {}", self.winner_name().unwrap_or("none"))?;
        writeln!(f, "cause: {}", self.cause.as_deref().unwrap_or("none"))?;
        writeln!(f, "decided_step: {}", or_none(v.decided_step))?;
        writeln!(f, "end_step: {}", or_none(v.end_step))?;
        writeln!(f, "score: {left} {}, {right} {}", v.score[0], v.score[1])?;
        for var in &self.vars {
            let show = |x: f64| {
                if var.flag {
                    (x != 0.0).to_string()
                } else {
                    x.to_string()
                }
            };
            writeln!(
                f,
                "{}: {left} {}, {right} {}",
                var.name,
                show(var.values[0]),
                show(var.values[1])
            )?;
        }
        writeln!(
            f,
            "rewards: {left} {}, {right} {}",
            v.match_reward[0], v.match_reward[1]
        )?;
        if !v.done {
            writeln!(f, "the episode did not end (stopped at step {})", v.step)?;
        }
        for e in &self.ignored {
            writeln!(
                f,
                "ignored (after the episode's end): step {} {} {}",
                e.step, e.event_name, e.agent_name
            )?;
        }
        Ok(())
    }
}

/// The `--json` object: `{"state": "hit(left)", "winner": "left", ..., "rewards": {"left": 10.0,
/// "right": -10.0}, ...}`, in this key order.
#[derive(Serialize)]
struct Json<'a> {
    state: &'a str,
    winner: Option<&'a str>,
    cause: Option<&'a str>,
    decided_step: Option<u32>,
    end_step: Option<u32>,
    /// Each fencer's match reward (`null` where it is not a finite number).
    rewards: Sides<'a, Option<f64>>,
    /// Scripted events after the episode's end.
    ignored: Vec<Ignored<'a>>,
    /// Touches scored, per fencer.
    score: Sides<'a, u32>,
    /// The fencer last recorded by `record`, if any.
    recorded: Option<&'a str>,
    /// The declared outcome's kind (`win`, `draw`, `foul`, `timeout`), once decided.
    outcome: Option<&'static str>,
    /// Who the outcome is by: the winner of a win, the fouler (or `both`) of a foul; else null.
    by: Option<&'a str>,
    /// The per-fencer variables: `{"cards": {"left": 1, "right": 0}}`; left out for a file that
    /// declares none.
    #[serde(skip_serializing_if = "Option::is_none")]
    vars: Option<Vars<'a>>,
}

/// A scripted event that came after the episode's end.
#[derive(Serialize)]
struct Ignored<'a> {
    step: u32,
    event: &'a str,
    agent: &'a str,
}

impl Serialize for ScriptRun {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = &self.verdict;
        let names = self.agents.each_ref().map(String::as_str);
        Json {
            state: &self.state,
            winner: self.winner_name(),
            cause: self.cause.as_deref(),
            decided_step: v.decided_step,
            end_step: v.end_step,
            rewards: Sides(names, v.match_reward.map(finite)),
            ignored: self
                .ignored
                .iter()
                .map(|e| Ignored {
                    step: e.step,
                    event: &e.event_name,
                    agent: &e.agent_name,
                })
                .collect(),
            score: Sides(names, v.score),
            recorded: self.recorded.map(|a| self.name(a)),
            outcome: v.ending.map(|e| e.kind()),
            by: self.outcome_by(),
            vars: (!self.vars.is_empty()).then_some(Vars(self)),
        }
        .serialize(s)
    }
}

/// One value per fencer, keyed by the fencers' names (left's first).
struct Sides<'a, T>([&'a str; 2], [T; 2]);

impl<T: Serialize> Serialize for Sides<'_, T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(2))?;
        for (k, v) in self.0.iter().zip(&self.1) {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// The variables by name: counters as numbers, flags as truth values.
struct Vars<'a>(&'a ScriptRun);

impl Serialize for Vars<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let names = self.0.agents.each_ref().map(String::as_str);
        let mut m = s.serialize_map(Some(self.0.vars.len()))?;
        for v in &self.0.vars {
            if v.flag {
                m.serialize_entry(&v.name, &Sides(names, v.values.map(|x| x != 0.0)))?;
            } else {
                m.serialize_entry(&v.name, &Sides(names, v.values.map(counter_json)))?;
            }
        }
        m.end()
    }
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
