//! The transport's errors, each with the facts needed to act on it.

use thiserror::Error;

use crate::protocol::ErrorCode;

#[derive(Debug, Error)]
pub enum IpcError {
    /// An engine name that cannot become an iceoryx2 file prefix.
    #[error("engine name {name:?}: {why}")]
    Name { name: String, why: String },
    /// iceoryx2 refused an operation.
    #[error("{what}: {message}")]
    Iceoryx { what: String, message: String },
    /// No engine of that name answered in time.
    #[error(
        "no piste engine named {name:?} answered within {secs} s (is `piste serve --name {name}` running?)"
    )]
    NoEngine { name: String, secs: f64 },
    /// The engine stopped or died while this learner was attached.
    #[error("the piste engine {name:?} is gone: {why}")]
    EngineGone { name: String, why: String },
    /// The engine refused a request.
    #[error("{message}")]
    Refused { code: ErrorCode, message: String },
    /// The engine sent something this learner cannot read.
    #[error("protocol: {0}")]
    Protocol(String),
    /// A bad argument or setting.
    #[error("{0}")]
    Config(String),
    /// The rule file or its `--set` overrides could not be loaded.
    #[error(transparent)]
    Rules(#[from] piste_sim::LoadRulesError),
    /// An opponent (`--left`/`--right`) that cannot be resolved.
    #[error("--{side}: {source}")]
    Opponent {
        side: &'static str,
        #[source]
        source: piste_sim::SimError,
    },
    /// The engine could not be built or reset (the match, the batch).
    #[error(transparent)]
    Sim(#[from] piste_sim::SimError),
}

pub(crate) fn ice(what: impl Into<String>) -> impl FnOnce(&dyn std::fmt::Debug) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx {
        what,
        message: format!("{e:?}"),
    }
}

/// Shorthand: map any iceoryx2 error into [`IpcError::Iceoryx`] with a description of what failed.
pub(crate) trait IceExt<T> {
    fn ice(self, what: &str) -> Result<T, IpcError>;
}

impl<T, E: std::fmt::Debug> IceExt<T> for Result<T, E> {
    fn ice(self, what: &str) -> Result<T, IpcError> {
        self.map_err(|e| ice(what)(&e))
    }
}
