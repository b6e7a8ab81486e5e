//! piste-sim: the lockstep engine. A `Match` steps both fencers' actions through MuJoCo physics, turns
//! contacts and positions into the rule file's events, lets the referee of piste-rules decide, and
//! writes observations and rewards; a `Batch` steps many matches on a thread pool; replays re-simulate
//! a match to the bit.

mod actor;
mod arena;
mod batch;
mod contest;
mod error;
mod events;
mod hash;
mod layout;
mod limits;
mod model;
mod model_file;
mod observation;
mod opponent;
mod pool;
mod replay;
mod rng;
mod scoreboard;
mod simulate;
mod start;
mod tally;
mod vocabulary;

// The public surface, curated: what the bindings, the engine server and the tests need. The
// modules stay private, so a path such as `piste_sim::replay::hex` is not part of the API.

// A match, a batch of matches, and what they report.
pub use arena::{Arena, FRAME_SKIP};
pub use batch::{Batch, BatchSpec, EnvInfo, Outputs, Player};
pub use contest::{
    DEFAULT_TIME_LIMIT, Drift, Fault, Match, MatchSpec, MatchSpecBuilder, Outcome, STEP_CAP_FACTOR,
    Snapshot,
};
pub use error::{ActorFormatError, LoadRulesError, ReplayFormatError, SimError};
pub use events::EventBinding;
pub use layout::{
    FENCER_NJ as FENCING_ACTION_SIZE, FencerPoints, JOINTS, Layout, ObservationKind, PlayerIds,
};
pub use model::{FENCING_CONTROL_RANGE, PlayerModel, SportModel, mjcf};
pub use vocabulary::vocabulary;

// What a fencer observes: the size of fencing's observation and where each part of it begins
// (the table in docs/observation.md). A sport's sizes are its model's (`SportModel::obs_size`,
// `SportModel::action_size`).
pub use observation::{
    FENCING_OBS_SIZE, OPPONENT_TIP_TO_OWN as OBS_OPPONENT_TIP_TO_OWN, QPOS as OBS_QPOS,
    QVEL as OBS_QVEL, RATES as OBS_RATES, TIME as OBS_TIME, TIP_TO_OPPONENT as OBS_TIP_TO_OPPONENT,
    TORSO_TO_TIP as OBS_TORSO_TO_TIP,
};

// Policies that play a side inside the engine: built-in, an exported actor, an options actor.
pub use actor::{
    Actor, ActorPolicy, Choice as OptionChoice, Distribution,
    FORMAT_VERSION as ACTOR_FORMAT_VERSION, NoDistribution, Op, OptionsActor, OptionsPolicy,
    Output as ActorOutput, SUFFIX as ACTOR_SUFFIX, standard_normals,
};
pub use opponent::{
    BUILT_IN as BUILT_IN_POLICIES, Policy, PolicyState, built_in as built_in_policy,
    resolve as resolve_policy,
};

// Seeded generators.
pub use rng::{Rng, Stream as RngStream, episode_rng};

// Replays: recording a match, re-simulating it to the bit.
pub use replay::{
    MAX_ACTION_SIZE as MAX_REPLAY_ACTION_SIZE, Recorder, Replay, ReplayHeader, Verification,
    earlier_version_file, hex as to_hex, play as play_replay, verify as verify_replay,
};

// Outcome counts and the scoreboard a viewer shows.
pub use scoreboard::{Board, HOLD_STEPS as SCOREBOARD_HOLD_STEPS, Scoreboard};
pub use tally::{Category, Tally};

// Caps on a batch's size and the memory it may take.
pub use limits::{
    MAX_ENVS, MAX_EPISODES, MAX_RANDOM_INIT, MAX_THREADS, available_bytes, check_batch,
};

// `piste simulate` and `piste replay verify`, as values the command line prints.
pub use simulate::{
    Modes, RecordedMatch, ReplayMatchError, SimulateArgs, SimulateError, Simulation, load_rules,
    match_for, simulate, verify_file,
};

/// The MuJoCo version piste links (the PyPI wheel's library).
pub const MUJOCO_VERSION: &str = "3.17.0";
