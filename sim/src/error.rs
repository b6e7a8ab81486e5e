//! The engine's errors, each carrying the facts a user needs to fix the cause.

use thiserror::Error;

use crate::model::PlayerModel;

/// Everything that can go wrong building or stepping a match.
#[derive(Debug, Error)]
pub enum SimError {
    /// The rule file names a model piste does not ship.
    #[error("unknown sport model `{name}`; piste ships: {}", known.join(", "))]
    UnknownModel { name: String, known: Vec<String> },
    /// MuJoCo refused the generated model.
    #[error("the `{sport}` model did not compile: {message}")]
    Model { sport: String, message: String },
    /// A model file a rule file names by its path that breaks the naming scheme (docs/sports.md).
    #[error("the model file `{model}` breaks the naming scheme (docs/sports.md): {}", problems.join("; "))]
    ModelFile {
        model: String,
        problems: Vec<String>,
    },
    /// A model file whose two players differ in coordinates or motors: one policy could not play
    /// either side.
    #[error("the model's players differ: left has {} positions, {} velocities and {} motors, right {}, {} and {} (both players need the same parts under their prefix)", left.0, left.1, left.2, right.0, right.1, right.2)]
    UnevenPlayers {
        left: (usize, usize, usize),
        right: (usize, usize, usize),
    },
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
    /// A built-in policy written for one layout, asked to play a sport of another.
    #[error(
        "the built-in opponent `{policy}` plays {obs} observations and {act} controls; a {sport} player has {sport_obs} observations and {sport_act} controls"
    )]
    PolicySizes {
        policy: String,
        obs: usize,
        act: usize,
        sport: String,
        sport_obs: usize,
        sport_act: usize,
    },
    /// A built-in policy written for one model's bodies (the sumo pusher, for the ant), asked to play
    /// a sport whose players are other bodies.
    /// `plays` and `sport_player` say which bodies (of which sport) and their sizes.
    #[error("the built-in opponent `{policy}` plays {plays}; a {sport} player is {sport_player}")]
    PolicyBodies {
        policy: String,
        plays: &'static str,
        sport: String,
        sport_player: String,
    },
    /// An action array of the wrong length.
    #[error("{who}'s action has {got} values; the {sport} player has {expected} motors")]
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
    /// An in-engine player's action holding NaN or infinity: the player's fault, not the rules'.
    #[error(
        "the in-engine player {player} ({side}, env {env}) output {value} for its action value {index} at step {step}; a player's actions must be finite, so this player cannot play this match"
    )]
    PlayerActionNotFinite {
        player: String,
        side: String,
        env: usize,
        index: usize,
        value: f64,
        step: u32,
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
    /// A `random_init` that is negative, NaN, infinite or above `limits::MAX_RANDOM_INIT`.
    #[error(
        "random_init must be a number from 0 to {}, not {value}",
        crate::limits::MAX_RANDOM_INIT
    )]
    RandomInit { value: f64 },
    /// A rule file's `start turn` that cannot be made: its range under the parameters' overrides
    /// is not one, or the model's players have no free root joint to turn.
    #[error("the rules turn sport `{sport}`'s start (`start turn`), but {problem}")]
    StartTurn { sport: String, problem: String },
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
    /// An opponent name that is neither built in nor an actor file, with the built-in name it is
    /// closest to when it looks like a typo of one.
    #[error(
        "unknown opponent `{name}`; {} built-in opponents are {}, or give the path of an actor file \
         (*{suffix}) or, from Python and the piste command, of an SB3 checkpoint (*.zip)",
        suggestion.as_ref().map_or("the".into(), |s| format!("did you mean `{s}`? The")),
        known.join(", ")
    )]
    UnknownOpponent {
        name: String,
        suggestion: Option<String>,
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
    #[error("actor file {path}: {source}")]
    Actor {
        path: String,
        #[source]
        source: ActorFormatError,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Why a rule file and its `--set NAME=VALUE` overrides could not be loaded (`load_rules`).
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

/// What is wrong with an actor file (`Actor::parse`, `OptionsActor::parse`): each variant names the
/// field being read (`field`), where it lies (`at`, a byte offset) and what was expected and found.
#[derive(Debug, Error)]
pub enum ActorFormatError {
    /// The path is not a regular file.
    #[error("not a regular file")]
    NotAFile,
    /// A file larger than any actor file (refused before it is read).
    #[error("{len} bytes is more than an actor file may hold ({max})")]
    TooLarge { len: u64, max: u64 },
    /// The file does not start with the magic tag; `hint` says how to make one.
    #[error("not a piste actor file (it does not start with \"PISTEACT\"); {hint}")]
    NotAnActor { hint: &'static str },
    /// A network file of a format version this piste does not read.
    #[error(
        "format version {version}; this piste reads versions 1, 2 and 4 (re-export the checkpoint)"
    )]
    Version { version: u32 },
    /// An options (DAC) file of another format version than `expected`.
    #[error("format version {version}; an options (DAC) actor file is version {expected}")]
    OptionsVersion { version: u32, expected: u32 },
    /// The file ends (at byte `len`) inside `field`, `n` bytes read from byte `at`.
    #[error(
        "truncated: the file ends at byte {len} while reading {field} ({n} bytes from byte {at})"
    )]
    Truncated {
        field: String,
        len: usize,
        n: usize,
        at: usize,
    },
    /// The file ends (at byte `len`) before its checksum.
    #[error("truncated: the file ends at byte {len} before its checksum")]
    NoChecksum { len: usize },
    /// A size outside 1 to `max`.
    #[error("{field} is {found} (at byte {at}); it must be 1 to {max}")]
    OutOfRange {
        field: String,
        found: usize,
        at: usize,
        max: usize,
    },
    /// A single value that is NaN or infinite.
    #[error("{field} is {found} (at byte {at}); values must be finite")]
    NotFinite {
        field: String,
        found: f32,
        at: usize,
    },
    /// Value `index` of an array that is NaN or infinite.
    #[error("{field}: value {index} is {found} (at byte {at}); values must be finite")]
    NotFiniteValue {
        field: String,
        index: usize,
        found: f32,
        at: usize,
    },
    /// A metadata block larger than `max` bytes.
    #[error("metadata of {len} bytes; at most {max} are allowed")]
    MetadataTooLarge { len: usize, max: usize },
    /// Metadata that is JSON but not an object.
    #[error("the metadata is not a JSON object")]
    MetadataNotObject,
    /// Metadata that is not JSON.
    #[error("the metadata is not valid JSON: {0}")]
    MetadataJson(#[source] serde_json::Error),
    /// More layers than a network may have.
    #[error("{found} layers; at most {max} are allowed")]
    TooManyLayers { found: usize, max: usize },
    /// A dense layer whose input size is not the width of the layer before it.
    #[error("layer {layer} (dense, at byte {at}) takes {found} inputs but receives {expected}")]
    LayerInputs {
        layer: usize,
        at: usize,
        expected: usize,
        found: usize,
    },
    /// A network with more than `max` parameters.
    #[error("more than {max} parameters")]
    TooManyParameters { max: usize },
    /// A layer kind this piste does not know.
    #[error("layer {layer} (at byte {at}) has unknown kind {found}")]
    UnknownLayer { layer: usize, at: usize, found: u8 },
    /// A clamp layer whose minimum is above its maximum.
    #[error("layer {layer} clamps to [{min}, {max}], an empty range")]
    EmptyClamp { layer: usize, min: f64, max: f64 },
    /// The last layer's width is not the action size.
    #[error("the network outputs {found} values but the action size is {expected}")]
    OutputSize { expected: usize, found: usize },
    /// An output mode this piste does not know.
    #[error("unknown output mode {found} (1 = clip, 2 = unscale)")]
    UnknownOutputMode { found: u8 },
    /// An action whose lower bound is above its upper bound.
    #[error("action {action}'s bounds [{low}, {high}] are empty")]
    EmptyBounds { action: usize, low: f64, high: f64 },
    /// A distribution kind this piste does not know.
    #[error("unknown distribution kind {found} (0 = none, 1 = Gaussian, 2 = squashed Gaussian)")]
    UnknownDistribution { found: u8 },
    /// A Gaussian distribution after a network whose output mode is not clip.
    #[error("a Gaussian distribution needs the clip output mode (PPO, A2C)")]
    GaussianOutput,
    /// A squashed Gaussian that does not fit its network (`latent` layers; at most `max_latent`).
    #[error(
        "a squashed Gaussian needs the unscale output mode, a final tanh and a latent of 1 to {max_latent} layers (got {latent})"
    )]
    SquashedShape { latent: usize, max_latent: usize },
    /// A log_std head that does not map the latent's width to the action size.
    #[error(
        "the log_std head maps {found_in} values to {found_out}; it must map the latent's {expected_in} to {expected_out}"
    )]
    LogStdHead {
        found_in: usize,
        found_out: usize,
        expected_in: usize,
        expected_out: usize,
    },
    /// log_std's clamp whose minimum is above its maximum.
    #[error("log_std is clamped to [{min}, {max}], an empty range")]
    EmptyLogStd { min: f64, max: f64 },
    /// An options file with no options or more than `max`.
    #[error("{found} options; there must be 1 to {max}")]
    OptionCount { found: usize, max: usize },
    /// An option choice this piste does not know.
    #[error("unknown option choice {found} (1 = deterministic, 2 = sampled)")]
    UnknownChoice { found: u8 },
    /// A network embedded in an options file (`field`, at byte `at`) that is itself bad.
    #[error("{field} (at byte {at}): {source}")]
    Network {
        field: String,
        at: usize,
        #[source]
        source: Box<ActorFormatError>,
    },
    /// A network embedded in an options file that maps the wrong sizes.
    #[error(
        "{field} maps {found_in} values to {found_out}; it must map {expected_in} to {expected_out}"
    )]
    NetworkShape {
        field: String,
        found_in: usize,
        found_out: usize,
        expected_in: usize,
        expected_out: usize,
    },
    /// A network that does not fit the players of the sport it was asked to play (`sport_obs`
    /// observations in, `sport_act` controls out).
    #[error(
        "the network maps {obs} observations to {act} actions; a {sport} player has {sport_obs} observations and {sport_act} controls"
    )]
    WrongSizes {
        obs: usize,
        act: usize,
        sport: String,
        sport_obs: usize,
        sport_act: usize,
    },
    /// A file whose player record (the model its player was trained on) names another model than
    /// the sport's players are. The records are boxed: this error travels inside every `SimError`.
    #[error(
        "its player was trained on the `{}` model (sha256 {}); a {sport} player is the `{}` model (sha256 {}): re-train or export it for that sport",
        .file.name, .file.sha256, .sport_player.name, .sport_player.sha256
    )]
    OtherModel {
        file: Box<PlayerModel>,
        sport: String,
        sport_player: Box<PlayerModel>,
    },
    /// A fencer's file asked to play a fencing model whose motors have other control ranges than the
    /// [-2, 2] it was trained in (the fencer's record does not cover the arena's ranges).
    #[error(
        "its player is a fencer, trained with every control in [-2, 2]; this {sport} model's control ranges are {bounds:?}: re-train it for that model"
    )]
    OtherRange {
        sport: String,
        bounds: Vec<[f64; 2]>,
    },
    /// A player record that is not `{"model": name, "model_sha256": hex, "obs_size": n,
    /// "action_size": n}` with the network's own sizes.
    #[error("its player record {detail}")]
    PlayerRecord { detail: String },
    /// Bytes left over around the checksum (`place`: "after" or "before").
    #[error("{count} unexpected bytes {place} the checksum")]
    TrailingBytes { count: usize, place: &'static str },
    /// The checksum does not match the bytes.
    #[error(
        "checksum mismatch: the file was altered or damaged after it was written (re-export it)"
    )]
    Checksum,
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
    /// A header whose action size is 0 or above what any model has.
    #[error("the header's action size {n} is outside 1 to {cap}")]
    ActionSize { n: usize, cap: usize },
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
            suggestion: Some("lunge".into()),
            known: &crate::opponent::BUILT_IN,
            suffix: crate::actor::SUFFIX,
        };
        assert_eq!(
            e.to_string(),
            "unknown opponent `lungee`; did you mean `lunge`? The built-in opponents are stationary, \
             random, lunge, retreat, pusher, or give the path of an actor file (*.piste-actor) or, from Python \
             and the piste command, of an SB3 checkpoint (*.zip)"
        );
        // A name close to a built-in one is taken for its typo; one far from all is not.
        let typo = crate::opponent::resolve("retraet")
            .err()
            .map(|e| e.to_string());
        assert!(typo.is_some_and(|m| m.contains("did you mean `retreat`?")));
        let far = crate::opponent::resolve("fencer")
            .err()
            .map(|e| e.to_string());
        assert!(far.is_some_and(|m| !m.contains("did you mean")));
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
