//! piste-sim: the lockstep engine. A `Match` steps both fencers' actions through MuJoCo physics, turns
//! contacts and positions into the rule file's events, lets the referee of piste-rules decide, and
//! writes observations and rewards; a `Batch` steps many matches on a thread pool; replays re-simulate
//! a match to the bit.

pub mod arena;
pub mod error;
pub mod layout;
pub mod model;

pub use arena::{Arena, FRAME_SKIP};
pub use error::SimError;
pub use layout::{JOINTS, NJ};
pub use model::SportModel;
