//! The two fencers. Every rule is written for "a fencer and its opponent", so the referee only ever
//! needs the pair and a way to swap sides.

/// One of the two fencers; the discriminant is the index used everywhere (arrays, observations).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Agent {
    /// The first agent the rule file names (`left` in foil), standing at y = -1.
    Left = 0,
    /// The second agent the rule file names (`right` in foil), standing at y = +1.
    Right = 1,
}

impl Agent {
    /// Both fencers in index order: the order in which same-step events of one kind are applied.
    pub const BOTH: [Agent; 2] = [Agent::Left, Agent::Right];

    /// 0 for `Left`, 1 for `Right`.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The other fencer.
    pub fn opponent(self) -> Agent {
        match self {
            Agent::Left => Agent::Right,
            Agent::Right => Agent::Left,
        }
    }

    /// The agent with this index (0 or 1); `None` otherwise.
    pub fn from_index(index: usize) -> Option<Agent> {
        match index {
            0 => Some(Agent::Left),
            1 => Some(Agent::Right),
            _ => None,
        }
    }
}
