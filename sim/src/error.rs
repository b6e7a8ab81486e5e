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
    /// The rule file declares more events than the engine's 64-bit event mask holds.
    #[error("{declared} events declared; the engine handles at most {max}")]
    TooManyEvents { declared: usize, max: usize },
    /// A caller-provided buffer has the wrong size.
    #[error("buffer `{name}` holds {got} values; {expected} are needed")]
    Buffer {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    /// A `random_init` that is negative, NaN or infinite.
    #[error("random_init must be a finite value >= 0, not {value}")]
    RandomInit { value: f64 },
    /// A step asked of a match whose episode has ended.
    #[error("the episode is over; reset the match before stepping it")]
    EpisodeOver,
    /// A batch of zero envs.
    #[error("a batch needs at least one env (n_envs >= 1)")]
    NoEnvs,
    /// A batch of zero threads.
    #[error("a batch needs at least one thread (threads >= 1)")]
    NoThreads,
    /// More envs than one batch may hold.
    #[error("n_envs = {got} is above the limit of {limit} envs per batch")]
    TooManyEnvs { got: usize, limit: usize },
    /// More threads than one batch may run on.
    #[error("threads = {got} is above the limit of {limit} threads")]
    TooManyThreads { got: usize, limit: usize },
    /// A batch whose estimated memory exceeds what the process may still use (`have`, from `what`).
    #[error(
        "n_envs = {n_envs} needs about {} of memory ({} per env); {what} is {}",
        crate::limits::mb(*need),
        crate::limits::mb(*per_env),
        crate::limits::mb(*have)
    )]
    Memory {
        n_envs: usize,
        need: u64,
        per_env: u64,
        have: u64,
        what: &'static str,
    },
    /// The batch's thread pool could not be started.
    #[error("could not start {threads} threads: {source}")]
    ThreadPool {
        threads: usize,
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
    /// An env index outside the batch.
    #[error("env {env} out of range (n_envs = {n_envs})")]
    EnvOutOfRange { env: usize, n_envs: usize },
    /// An opponent name that is neither built in nor an actor file.
    #[error(
        "unknown opponent `{name}`; the built-in opponents are {}, or give the path of an actor file (*{suffix})",
        known.join(", ")
    )]
    UnknownOpponent {
        name: String,
        known: &'static [&'static str],
        suffix: &'static str,
    },
    /// A stable-baselines3 checkpoint given where an actor file is needed.
    #[error(
        "`{name}` is a stable-baselines3 checkpoint; export its actor first with \
         piste.export_actor (the Python envs and `piste simulate` do this for you)"
    )]
    Sb3Checkpoint { name: String },
    /// A path with no file name, where a file is to be written.
    #[error("{} is not a file path", path.display())]
    NotAFilePath { path: std::path::PathBuf },
    /// A replay whose controls go on after its episode ended.
    #[error("the replay goes on after its episode ended at step {step}")]
    ReplayPastEnd { step: usize },
    /// A replay file that cannot be read: truncated, altered, foreign or too large.
    #[error("replay {path}: {source}")]
    Replay {
        path: String,
        #[source]
        source: ReplayFormatError,
    },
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

/// Why a rule file and its `--set NAME=VALUE` overrides could not be loaded (`cli::load_rules`).
#[derive(Debug, Error)]
pub enum LoadRulesError {
    /// The rule file could not be read or compiled: its diagnostics, compiler-style.
    #[error(transparent)]
    Rules(#[from] piste_rules::Diagnostics),
    /// A `--set` argument that is not `NAME=VALUE` with a number.
    #[error("--set {arg}: {source}")]
    Set {
        arg: String,
        #[source]
        source: piste_rules::RulesError,
    },
    /// An override the rules reject (an unknown parameter, a value out of its range).
    #[error(transparent)]
    Params(piste_rules::RulesError),
}

/// What is wrong with a replay's bytes (`Replay::from_bytes`).
#[derive(Debug, Error)]
pub enum ReplayFormatError {
    #[error("not a piste replay (the file does not start with PISTERPL)")]
    NotAReplay,
    /// Fewer bytes than the magic, version, header length and checksum take.
    #[error("truncated: {len} bytes, too short for a replay's header and checksum")]
    TooShort { len: usize },
    #[error("replay format version {version}; this piste reads version {reads}")]
    Version { version: u32, reads: u32 },
    #[error("truncated: the file ends before its checksum")]
    NoChecksum,
    /// The file ends inside the part named `what`.
    #[error("truncated: the file ends inside the {what}")]
    Truncated { what: &'static str },
    #[error("bad header: {0}")]
    Header(#[source] serde_json::Error),
    /// A count above what any replay holds.
    #[error("{what} {n} exceeds the limit of {cap}")]
    OverLimit {
        what: &'static str,
        n: usize,
        cap: usize,
    },
    #[error("{count} unexpected bytes after the final hash")]
    TrailingBytes { count: usize },
    #[error("checksum mismatch: the file was altered or damaged")]
    Checksum,
    /// A file larger than any replay (refused before it is read).
    #[error("{len} bytes is more than any replay holds")]
    TooLarge { len: u64 },
}

#[cfg(test)]
mod tests {
    use super::*;

    // The variants replaced strings the tests and users already read: their text must not move.
    #[test]
    fn typed_errors_print_the_sentences_they_replaced() {
        let e = SimError::UnknownOpponent {
            name: "lungee".into(),
            known: &crate::opponent::BUILT_IN,
            suffix: crate::actor::SUFFIX,
        };
        assert_eq!(
            e.to_string(),
            "unknown opponent `lungee`; the built-in opponents are stationary, random, lunge, \
             retreat, or give the path of an actor file (*.piste-actor)"
        );
        let e = SimError::Sb3Checkpoint {
            name: "m.zip".into(),
        };
        assert_eq!(
            e.to_string(),
            "`m.zip` is a stable-baselines3 checkpoint; export its actor first with \
             piste.export_actor (the Python envs and `piste simulate` do this for you)"
        );
        let e = SimError::Memory {
            n_envs: 4,
            need: 3 << 20,
            per_env: 512 << 10,
            have: 1 << 20,
            what: "the memory available",
        };
        assert_eq!(
            e.to_string(),
            "n_envs = 4 needs about 3 MB of memory (0.5 MB per env); the memory available is 1 MB"
        );
        let e = SimError::TooManyEvents {
            declared: 65,
            max: 64,
        };
        assert_eq!(
            e.to_string(),
            "65 events declared; the engine handles at most 64"
        );
        let e = SimError::EnvOutOfRange { env: 3, n_envs: 2 };
        assert_eq!(e.to_string(), "env 3 out of range (n_envs = 2)");
        let e = SimError::Replay {
            path: "r.replay".into(),
            source: ReplayFormatError::Truncated { what: "header" },
        };
        assert_eq!(
            e.to_string(),
            "replay r.replay: truncated: the file ends inside the header"
        );
    }
}
