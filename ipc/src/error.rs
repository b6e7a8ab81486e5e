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
    /// The engine's description (its hello reply) is not the JSON this learner reads.
    #[error("protocol: the engine's description: {0}")]
    Meta(#[from] serde_json::Error),
    /// The engine and this learner speak different protocol versions.
    #[error("protocol: the engine speaks protocol {engine}, this learner {learner}")]
    Version { engine: u32, learner: u32 },
    /// The engine lays its results out otherwise than this learner: `section` is where (the
    /// total size or a section's offset), `engine` and `learner` are its bytes on each side.
    #[error(
        "protocol: the engine's payload layout differs from this learner's \
         ({section}: {engine} bytes on the engine, {learner} here)"
    )]
    Layout {
        section: &'static str,
        engine: usize,
        learner: usize,
    },
    /// The node id in the engine's description is not a number.
    #[error("protocol: the engine's node id {0:?} is not a number")]
    NodeId(String),
    /// A result sample shorter than the layout.
    #[error("protocol: a result sample of {got} bytes; {expected} expected")]
    ShortSample { got: usize, expected: usize },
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

#[cfg(test)]
mod tests {
    use super::IpcError;
    use crate::meta::Meta;

    /// The protocol errors carry their facts, and their messages keep the `protocol:` prefix.
    #[test]
    fn protocol_errors_render_their_facts() {
        let bad = serde_json::from_slice::<Meta>(b"{\"protocol\": 4").unwrap_err();
        let e = IpcError::from(bad);
        assert!(matches!(e, IpcError::Meta(_)));
        assert!(
            e.to_string()
                .starts_with("protocol: the engine's description: "),
            "{e}"
        );
        let cases = [
            (
                IpcError::Version {
                    engine: 3,
                    learner: 4,
                },
                "protocol: the engine speaks protocol 3, this learner 4",
            ),
            (
                IpcError::Layout {
                    section: "total size",
                    engine: 128,
                    learner: 192,
                },
                "protocol: the engine's payload layout differs from this learner's \
                 (total size: 128 bytes on the engine, 192 here)",
            ),
            (
                IpcError::NodeId("x1".into()),
                "protocol: the engine's node id \"x1\" is not a number",
            ),
            (
                IpcError::ShortSample {
                    got: 8,
                    expected: 64,
                },
                "protocol: a result sample of 8 bytes; 64 expected",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
        }
    }
}
