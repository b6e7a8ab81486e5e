//! piste-sim: the lockstep engine. A `Match` steps both fencers' actions through MuJoCo physics, turns
//! contacts and positions into the rule file's events, lets the referee of piste-rules decide, and
//! writes observations and rewards; a `Batch` steps many matches on a thread pool; replays re-simulate
//! a match to the bit.

pub mod actor;
mod actor32;
mod arena;
mod batch;
mod contest;
pub mod distribution;
mod error;
mod events;
mod hash;
mod layout;
pub mod limits;
pub mod model;
pub mod observation;
pub mod opponent;
pub mod options_actor;
mod pool;
pub mod replay;
pub mod rng;
pub mod scoreboard;
mod simulate;
pub mod tally;
mod vocabulary;

pub use arena::{Arena, FRAME_SKIP};
pub use batch::{Batch, BatchSpec, EnvInfo, Outputs, Player};
pub use contest::{
    DEFAULT_TIME_LIMIT, Fault, Match, MatchSpec, MatchSpecBuilder, Outcome, STEP_CAP_FACTOR,
    Snapshot,
};
pub use error::{ActorFormatError, LoadRulesError, ReplayFormatError, SimError};
pub use events::EventBinding;
pub use layout::{JOINTS, NJ};
pub use model::SportModel;
pub use observation::OBS_SIZE;
pub use simulate::{
    Modes, RecordedMatch, ReplayMatchError, SimulateArgs, SimulateError, Simulation, load_rules,
    match_for, simulate, verify_file,
};
pub use vocabulary::vocabulary;

/// The MuJoCo version piste links (the PyPI wheel's library).
pub const MUJOCO_VERSION: &str = "3.17.0";
