//! Running the referee alone on a script, as `piste rules run` does: no physics, only the scripted
//! events, step by step until the episode ends.

use std::path::{Path, PathBuf};

use crate::agent::Agent;
use crate::diagnostics::Diagnostics;
use crate::error::RulesError;
use crate::limits::MAX_RUN_STEPS;
use crate::params::{Params, parse_set};
use crate::referee::{Event, NonFinite, Referee, Verdict};
use crate::ruleset::{EventKind, RuleSet};
use crate::vocabulary::Vocabulary;

use super::events::{EventsError, Script, ScriptedEvent};

/// The end of a script run: the last verdict, named for a reader, with the variables and the events
/// the run never reached. Its `Display` is `piste rules run`'s text; its JSON (serde) is `--json`'s
/// object.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptRun {
    /// The fencers' names, left's first.
    pub agents: [String; 2],
    /// The verdict of the last step run.
    pub verdict: Verdict,
    /// The name of the state the run ended in (`hit(left)`).
    pub state: String,
    /// The name of the current terminal state's cause, once decided.
    pub cause: Option<String>,
    /// The fencer last recorded by `record`, if any.
    pub recorded: Option<Agent>,
    /// The per-fencer variables (`var`, `flag`) at the end, in file order.
    pub vars: Vec<VarValues>,
    /// Scripted events after the episode's end, which the referee never saw.
    pub ignored: Vec<ScriptedEvent>,
    /// The value that came out NaN or infinite, where the run stopped (the engine stops there too).
    pub non_finite: Option<NonFinite>,
}

/// One per-fencer variable's values at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct VarValues {
    /// Its name in the rule file.
    pub name: String,
    /// A flag (`flag`, a truth value: 0 false, anything else true) rather than a counter (`var`).
    pub flag: bool,
    /// Left's value, then right's.
    pub values: [f64; 2],
}

impl ScriptRun {
    /// A fencer's name.
    pub fn name(&self, a: Agent) -> &str {
        &self.agents[a.index()]
    }

    /// The winner's name, if the match has one.
    pub fn winner_name(&self) -> Option<&str> {
        self.verdict.winner.map(|a| self.name(a))
    }

    /// The variable of that name.
    pub fn var(&self, name: &str) -> Option<&VarValues> {
        self.vars.iter().find(|v| v.name == name)
    }
}

/// Why a script could not run; each names what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The rule file does not compile (every diagnostic).
    #[error("{0}")]
    Rules(Diagnostics),
    /// A `--set NAME=VALUE` that is malformed or names no parameter, or a value out of range.
    #[error("{0}")]
    Params(#[from] RulesError),
    /// The events file cannot be read or is not a script of these rules' events.
    #[error("{}: {source}", path.display())]
    Events {
        /// The events file.
        path: PathBuf,
        /// What is wrong with it (boxed: the other variants are small).
        #[source]
        source: Box<EventsError>,
    },
    /// A value of the rule file came out NaN or infinite on a step, as the engine would report it.
    #[error("{0}")]
    NonFinite(Box<NonFinite>),
}

/// Loads the rule file at `rules` (checked against `vocab` when given), applies the `--set
/// NAME=VALUE` overrides `sets` in order, reads the events file `events` and runs it (`run_script`).
pub fn run_script_file(
    rules: &Path,
    events: &Path,
    sets: &[String],
    vocab: Option<&Vocabulary>,
    seed: u64,
) -> Result<ScriptRun, ScriptError> {
    let rules = crate::check::load(rules, vocab).map_err(ScriptError::Rules)?;
    let overrides = sets
        .iter()
        .map(|s| parse_set(s))
        .collect::<Result<Vec<_>, _>>()?;
    let params = rules.resolve_params(&overrides)?;
    let script = Script::read(&rules, events).map_err(|source| ScriptError::Events {
        path: events.to_path_buf(),
        source: Box::new(source),
    })?;
    let run = run_script(&rules, &params, &script, seed);
    match run.non_finite {
        Some(nf) => Err(ScriptError::NonFinite(Box::new(nf))),
        None => Ok(run),
    }
}

/// Runs the referee alone on `script` until the episode ends, or until nothing but an event could
/// change the match and no event is left, or `MAX_RUN_STEPS` steps after the last scripted event. The
/// referee's draws (`random()`, `coin()`) are those of episode 0 of env 0 of a match under `seed`
/// (`piste simulate --seed SEED` draws the same).
pub fn run_script(rules: &RuleSet, params: &Params, script: &Script, seed: u64) -> ScriptRun {
    let script = script.events();
    let mut referee = Referee::new(rules, params);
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
        if referee.non_finite().is_some() {
            break;
        }
        if !verdict.decided
            && next >= script.len()
            && !clock_conditions
            && quiescent(rules, &referee)
        {
            break;
        }
    }
    let vars = rules
        .vars()
        .iter()
        .enumerate()
        .map(|(i, v)| VarValues {
            name: v.name.clone(),
            flag: v.flag,
            values: [Agent::Left, Agent::Right].map(|a| referee.var(a, i)),
        })
        .collect();
    ScriptRun {
        agents: rules.agent_names().map(str::to_string),
        verdict,
        state: rules.state_name(verdict.state).to_string(),
        cause: verdict.cause.map(|c| rules.cause_name(c).to_string()),
        recorded: referee.recorded(),
        vars,
        ignored: script[next..].to_vec(),
        non_finite: referee.non_finite().cloned(),
    }
}

/// Whether nothing but an event could still change the match: no timer runs and the current state
/// has no `when` rule.
fn quiescent(rules: &RuleSet, referee: &Referee) -> bool {
    let c = &rules.c;
    let st = &c.states[c.instances[usize::from(referee.verdict().state.0)].decl];
    !referee.timers_running() && st.rules.iter().all(|r| r.when.is_none())
}
