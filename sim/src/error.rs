//! The engine's errors, each carrying the facts a user needs to fix the cause.

use thiserror::Error;

/// Everything that can go wrong building or stepping a match.
#[derive(Debug, Error)]
pub enum SimError {
    /// The rule file names a model piste does not ship.
    #[error("unknown sport model `{name}`; piste ships: {}", known.join(", "))]
    UnknownModel { name: String, known: Vec<String> },
    /// MuJoCo refused the generated model.
    #[error("the `{sport}` model did not compile: {message}")]
    Model { sport: String, message: String },
    /// A name the engine or the rules need is not in the model.
    #[error("the model has no {kind} named `{name}`")]
    MissingName { kind: String, name: String },
    /// A rule file refers to a point or geom the sport's model lacks.
    #[error("{place} refers to `{name}`, which the `{sport}` model does not have{hint}")]
    UnboundName {
        place: String,
        name: String,
        sport: String,
        hint: String,
    },
    /// An action array of the wrong length.
    #[error("{who}'s action has {got} values; the {sport} fencer has {expected} motors")]
    ActionShape {
        who: String,
        expected: usize,
        got: usize,
        sport: String,
    },
    /// An action holding NaN or infinity.
    #[error("{who}'s action value {index} is {value}; actions must be finite")]
    ActionNotFinite {
        who: String,
        index: usize,
        value: f64,
    },
    /// A value of the rule file (a shaped term, a `let` it uses, an event condition) came out NaN or
    /// infinite on a step.
    #[error("{rules}{}: {detail}", env.map(|e| format!(" (env {e})")).unwrap_or_default())]
    NonFinite {
        rules: String,
        env: Option<usize>,
        detail: piste_rules::NonFinite,
    },
    /// The rule file could not be read or compiled.
    #[error("{0}")]
    Rules(String),
    /// A parameter override the rules reject.
    #[error("{0}")]
    Params(String),
    /// A caller-provided buffer has the wrong size.
    #[error("buffer `{name}` holds {got} values; {expected} are needed")]
    Buffer {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    /// A bad argument (an unknown opponent, a zero-sized batch, ...).
    #[error("{0}")]
    Invalid(String),
    /// A replay file that cannot be read or does not belong to these rules.
    #[error("replay {path}: {message}")]
    Replay { path: String, message: String },
    /// An actor file (an exported checkpoint opponent) that is truncated, altered, foreign or does
    /// not fit a fencer.
    #[error("actor file {path}: {message}")]
    Actor { path: String, message: String },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}
