//! piste-rules: the rule language of piste's sports.
//!
//! A rule file (see docs/rules.md) defines a sport's events, match states and transitions, timers,
//! terminal states with their outcomes and match rewards, shaped reward terms and named parameters.
//! This crate parses it with pest (`grammar.pest`), validates it (every problem in one pass, as
//! compiler-style `Diagnostics`), compiles it into a `RuleSet`, and runs it as a `Referee`, one call
//! per step.

mod agent;
mod ast;
pub mod cli;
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
mod source;
mod suggest;
mod summary;
mod timer;
mod vocabulary;

pub use agent::Agent;
pub use diagnostics::{Diagnostic, Diagnostics, Severity, SourceFile, Span};
pub use error::RulesError;
pub use measure::Measure;
pub use outcome::{Ending, Fouler};
pub use params::{ParamDecl, Params, parse_set};
pub use referee::{Event, NonFinite, Referee, Verdict};
pub use ruleset::{
    CauseId, Condition, EventDecl, EventId, EventKind, PointId, RewardTermDecl, RuleSet, StateId,
    TermId,
};
pub use suggest::closest;
pub use summary::describe_event;
pub use timer::TimerState;
pub use vocabulary::{ModelParts, Vocabulary};
