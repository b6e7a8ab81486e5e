//! piste-rules: the rule language of piste's sports.
//!
//! A rule file (see docs/rules.md) defines a sport's events, match states and transitions, timers,
//! terminal states with their outcomes and match rewards, shaped reward terms and named parameters.
//! This crate parses it with pest (`grammar.pest`), validates it (every problem in one pass, as
//! compiler-style `Diagnostics`), compiles it into a `RuleSet`, and runs it as a `Referee`, one call
//! per step. `check` and `run_script` are what `piste rules check` and `piste rules run` compute; the
//! command line prints them.

mod agent;
mod ast;
mod check;
mod compile;
mod diagnostics;
mod error;
mod expr;
pub mod limits;
mod measure;
mod outcome;
mod params;
mod parser;
mod referee;
mod ruleset;
mod script;
mod source;
mod start;
mod suggest;
mod summary;
mod timer;
mod vocabulary;

pub use agent::Agent;
pub use check::{CheckReport, check};
pub use diagnostics::{Diagnostic, Diagnostics, Severity, SourceFile, Span};
pub use error::RulesError;
pub use measure::Measure;
pub use outcome::{Ending, Fouler};
pub use params::{ParamDecl, Params, parse_set};
pub use referee::{Event, NonFinite, NonFiniteKind, Referee, Verdict};
pub use ruleset::{
    CauseId, Condition, EventDecl, EventId, EventKind, ModelFile, PointId, RewardTermDecl, RuleSet,
    StateId, TermId, VarDecl,
};

/// The key of the draw stream (`random()`, `coin()`) of one episode of one env under a match's
/// seed (`Referee::seed_draws`). A stream of its own: the engine's other generators never see it,
/// so a rule file that draws changes no other random number, and one that does not draw is
/// unaffected. An engine that seeds the rules apart from the match (a rules seed) passes that seed
/// here instead of the match's: the draws of rules seed R are those of match seed R.
pub fn draw_key(seed: u64, env_index: u64, episode: u64) -> u64 {
    use expr::mix64;
    // The tag keeps this stream apart from any other derived from the same triple.
    const TAG: u64 = 0x7275_6c65_5f64_7261; // "rule_dra"
    mix64(seed ^ mix64(env_index ^ mix64(episode ^ mix64(TAG))))
}
pub use script::{
    EventProblem, EventsError, Script, ScriptError, ScriptRun, ScriptedEvent, VarValues,
    run_script, run_script_file,
};
pub use start::{Bound, MAX_TURN_RANGE, NoiseKind, StartDecl, turn_range_problem};
pub use suggest::closest;
pub use summary::describe_event;
pub use timer::TimerState;
pub use vocabulary::{ModelParts, ModelProblem, ReadModelFile, Vocabulary};
