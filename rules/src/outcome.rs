//! How a match ended, as its terminal state declares it (`outcome win`, `outcome draw`, `outcome
//! foul`, `outcome timeout`). This is piste's one classification of outcomes: the engine carries it
//! in every verdict, and its tallies, scoreboard and Python's metrics all read it. A state's `cause`
//! stays a free name for people to read.

use crate::agent::Agent;

/// Who committed a foul.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fouler {
    /// One fencer.
    One(Agent),
    /// Both (a foul declared in a plain state, or `by both`).
    Both,
}

/// How a match ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Ending {
    /// This fencer won.
    Win(Agent),
    /// Neither won.
    Draw,
    /// A foul ended the match.
    Foul(Fouler),
    /// The rules' time ran out.
    Timeout,
}

impl Ending {
    /// The ending's kind as written in a rule file: `win`, `draw`, `foul` or `timeout`.
    pub fn kind(self) -> &'static str {
        match self {
            Ending::Win(_) => "win",
            Ending::Draw => "draw",
            Ending::Foul(_) => "foul",
            Ending::Timeout => "timeout",
        }
    }
}
