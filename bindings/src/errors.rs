//! Engine errors become the exceptions of `piste.errors` (one root, `piste.PisteError`). The classes
//! are defined in Python, where an exception can derive from both PisteError and ValueError.

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

/// Raises `piste.errors.<kind>(message)`.
pub fn raise(kind: &str, message: String) -> PyErr {
    Python::attach(|py| {
        let class = py.import("piste.errors").and_then(|m| m.getattr(kind));
        match class.and_then(|c| c.call1((message.clone(),))) {
            Ok(instance) => PyErr::from_value(instance),
            Err(_) => PyRuntimeError::new_err(message),
        }
    })
}

/// The longest timeout piste accepts, in seconds (about 11.6 days): past it a wait is a mistake, and
/// far past it a number of seconds is no `Duration` at all.
pub const MAX_TIMEOUT_S: f64 = 1e6;

/// A timeout in seconds as a `Duration`, or a `ConfigError` naming `what` and the bounds.
pub fn timeout(what: &str, s: f64) -> PyResult<std::time::Duration> {
    if s.is_finite() && (0.0..=MAX_TIMEOUT_S).contains(&s) {
        return Ok(std::time::Duration::from_secs_f64(s));
    }
    Err(raise(
        "ConfigError",
        format!("{what} is a number of seconds from 0 to {MAX_TIMEOUT_S:e}, not {s}"),
    ))
}

/// Issues a rule file's warnings, all in one `piste.RulesWarning` (nothing when there are none); an
/// error only where the warnings filter turns warnings into errors.
pub fn warn_rules(warnings: &piste_rules::Diagnostics) -> PyResult<()> {
    if warnings.warnings.is_empty() {
        return Ok(());
    }
    Python::attach(|py| {
        let class = py.import("piste.errors")?.getattr("RulesWarning")?;
        PyErr::warn(
            py,
            &class,
            &std::ffi::CString::new(warnings.to_string().replace('\0', " "))?,
            1,
        )
    })
}

/// Maps an engine error to the Python exception of its kind.
pub fn to_py(e: piste_sim::SimError) -> PyErr {
    raise(kind(&e), e.to_string())
}

/// The name of the `piste.errors` class an engine error raises.
pub fn kind(e: &piste_sim::SimError) -> &'static str {
    use piste_sim::SimError as E;
    match e {
        E::TooManyEvents { .. }
        | E::UnboundName { .. }
        | E::NonFinite { .. }
        | E::StartTurn { .. } => "RulesError",
        E::ActionShape { .. } | E::ActionNotFinite { .. } | E::Buffer { .. } => "ActionError",
        E::Replay { .. } => "ReplayError",
        E::Io { .. } => "PisteIOError",
        E::Actor { .. } | E::PlayerActionNotFinite { .. } => "CheckpointError",
        E::UnknownModel { .. }
        | E::Model { .. }
        | E::ModelFile { .. }
        | E::MissingName { .. }
        | E::UnevenPlayers { .. }
        | E::RandomInit { .. }
        | E::EpisodeOver
        | E::NoEnvs
        | E::NoThreads
        | E::TooManyEnvs { .. }
        | E::TooManyThreads { .. }
        | E::Memory { .. }
        | E::ThreadPool { .. }
        | E::EnvOutOfRange { .. }
        | E::UnknownOpponent { .. }
        | E::PolicySizes { .. }
        | E::PolicyBodies { .. }
        | E::Sb3Checkpoint { .. }
        | E::NotAFilePath { .. }
        | E::ReplayPastEnd { .. } => "ConfigError",
    }
}
