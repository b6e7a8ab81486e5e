//! The engine's description, sent as JSON in the reply to a learner's hello: sizes, names and the
//! payload layout, so the learner builds its spaces and views without loading the rules.

use serde::{Deserialize, Serialize};

use crate::protocol::ResultLayout;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Meta {
    pub protocol: u32,
    pub name: String,
    pub n_envs: usize,
    pub threads: usize,
    pub obs_size: usize,
    pub action_size: usize,
    /// Each motor's lower and upper control limits, in action order (the learner's action space).
    /// Defaulted when absent so that an older engine's meta is read far enough to be refused by its
    /// protocol number rather than by a missing field.
    #[serde(default)]
    pub action_low: Vec<f64>,
    #[serde(default)]
    pub action_high: Vec<f64>,
    pub term_names: Vec<String>,
    pub state_names: Vec<String>,
    pub cause_names: Vec<String>,
    pub agent_names: Vec<String>,
    /// "learner" or the opponent's name, per side (left, right).
    pub players: [String; 2],
    pub rules_path: String,
    pub rules_hash: String,
    pub time_limit: f64,
    /// The engine's step counter now (the next step is `step + 1`).
    pub step: u64,
    /// Whether the batch has been reset or stepped by a learner already.
    pub started: bool,
    /// The engine node's iceoryx2 id (a decimal u128): the learner watches it for death.
    pub engine_node: String,
    pub engine_pid: u32,
    /// Byte offsets in a reply payload.
    pub layout: ResultLayout,
}

/// The description as JSON text.
pub fn to_json(m: &Meta) -> String {
    serde_json::to_string(m).expect("the description serializes")
}
