//! The scoring box: what a spectator's display shows of a match after each step. Each fencer has a
//! light for a valid touch and one for a foul; beside them, the referee's state, the clock and the
//! score. Videos of replays draw it (`piste replay render`).
//!
//! The lights follow the referee, never the rewards, and hold the way a real box holds them: a touch
//! light comes on at the step its fencer's score goes up, a foul light when the referee enters a
//! terminal state whose declared outcome is a foul by that fencer (or by both): the outcome `piste
//! eval` counts fouls by. A light stays on while the match is decided and
//! for [`HOLD_STEPS`] after it came on otherwise, so that a bout's touch, scored and put back on guard
//! within one step, is still seen.

use piste_rules::{Agent, Ending, Fouler};

use crate::arena::FRAME_SKIP;
use crate::contest::Match;

/// How long a light stays on in an undecided match: 1 s at 20 steps per second.
pub const HOLD_STEPS: u32 = 20;

/// The display after one step (or after the reset).
#[derive(Debug, Clone, PartialEq)]
pub struct Board {
    /// The step just taken (0 after the reset).
    pub step: u32,
    /// Simulated time since the reset, in seconds.
    pub seconds: f64,
    /// The referee's state, as the rule file names it (`hit(left)`, `idle`).
    pub state: String,
    /// Touches scored.
    pub score: [u32; 2],
    /// A valid-touch light per fencer (left, right).
    pub touch: [bool; 2],
    /// A foul light per fencer.
    pub foul: [bool; 2],
    /// A terminal state has been reached.
    pub decided: bool,
    /// The winner of the terminal state, if any.
    pub winner: Option<Agent>,
    /// Why the terminal state was reached (its cause's name), once decided.
    pub cause: Option<String>,
    /// The episode is over.
    pub done: bool,
}

/// Turns a match's verdicts into boards, one step at a time: read it after the reset and after
/// every step. A verdict of step 0 is a new episode, which puts every light out.
#[derive(Debug, Clone, Default)]
pub struct Scoreboard {
    last_score: [u32; 2],
    touch_at: [Option<u32>; 2],
    foul_at: [Option<u32>; 2],
}

impl Scoreboard {
    /// The board after the step `m` has just taken (or after its reset).
    pub fn read(&mut self, m: &Match) -> Board {
        let rules = &m.spec().rules();
        let v = m.outcome().verdict;
        let step = v.step;
        if step == 0 {
            *self = Scoreboard {
                last_score: v.score,
                ..Scoreboard::default()
            };
        }
        for a in Agent::BOTH {
            let i = a.index();
            if v.score[i] > self.last_score[i] {
                self.touch_at[i] = Some(step);
            }
        }
        self.last_score = v.score;
        let cause = v.cause.map(|c| rules.cause_name(c).to_string());
        if let (true, Some(Ending::Foul(by))) = (v.decided, v.ending) {
            let owners: &[Agent] = match by {
                Fouler::One(Agent::Left) => &[Agent::Left],
                Fouler::One(Agent::Right) => &[Agent::Right],
                Fouler::Both => &Agent::BOTH,
            };
            for a in owners {
                self.foul_at[a.index()].get_or_insert(step);
            }
        }
        let lit =
            |at: Option<u32>| at.is_some_and(|s| v.decided || step.saturating_sub(s) < HOLD_STEPS);
        let timestep = m.arena().model().mj.opt().timestep;
        Board {
            step,
            seconds: f64::from(step) * FRAME_SKIP as f64 * timestep,
            state: rules.state_name(v.state).to_string(),
            score: v.score,
            touch: [lit(self.touch_at[0]), lit(self.touch_at[1])],
            foul: [lit(self.foul_at[0]), lit(self.foul_at[1])],
            decided: v.decided,
            winner: v.winner,
            cause: if v.decided { cause } else { None },
            done: m.outcome().terminated(),
        }
    }
}
