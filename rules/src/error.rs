//! Errors of the crate's API outside rule-file diagnostics.

use thiserror::Error;

/// A request the rule set cannot honour.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RulesError {
    /// A parameter override names no parameter of the rule set.
    #[error("unknown parameter `{name}`{}", suggestion.as_ref().map(|s| format!("; did you mean `{s}`?")).unwrap_or_default())]
    UnknownParam {
        /// The name given.
        name: String,
        /// The closest declared parameter, if any is close.
        suggestion: Option<String>,
    },
    /// An override value is NaN or infinite.
    #[error("parameter `{name}` must be a finite number, got {value}")]
    NonFiniteParam {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
    },
    /// A parameter used as a step count got a value that is not a whole number of steps in range.
    #[error(
        "parameter `{name}` counts steps, so it must be a whole number from 0 to {max}, got {value}"
    )]
    StepCount {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// The largest allowed.
        max: u32,
    },
    /// A `--set` argument is not `NAME=VALUE` with a number for VALUE.
    #[error("`--set {arg}`: {reason}")]
    BadSet {
        /// The argument as given.
        arg: String,
        /// What is wrong with it.
        reason: String,
    },
}
