//! piste-sim: the lockstep engine. A `Match` steps both fencers' actions through MuJoCo physics, turns
//! contacts and positions into the rule file's events, lets the referee of piste-rules decide, and
//! writes observations and rewards; a `Batch` steps many matches on a thread pool; replays re-simulate
//! a match to the bit.

pub mod actor;
pub mod actor32;
pub mod arena;
pub mod batch;
pub mod cli;
pub mod distribution;
pub mod error;
pub mod events;
pub mod hash;
pub mod layout;
pub mod limits;
pub mod r#match;
pub mod model;
pub mod observation;
pub mod opponent;
pub mod options_actor;
mod pool;
pub mod replay;
pub mod rng;
pub mod scoreboard;
pub mod tally;
pub mod vocabulary;

pub use arena::{Arena, FRAME_SKIP};
pub use batch::{Batch, BatchSpec, Controller, EnvInfo, Outputs};
pub use error::SimError;
pub use layout::{JOINTS, NJ};
pub use r#match::{Fault, Match, MatchSpec, Outcome, STEP_CAP_FACTOR, Snapshot};
pub use model::SportModel;
pub use observation::OBS_SIZE;
pub use vocabulary::vocabulary;

/// The MuJoCo version piste links (the PyPI wheel's library).
pub const MUJOCO_VERSION: &str = "3.17.0";
