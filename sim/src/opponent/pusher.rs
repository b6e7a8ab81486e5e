//! `pusher`: sumo's scripted ant. It walks toward the opponent's torso and keeps walking, so it
//! pushes. The law is the reference gait of `tests/oracle/sumo_pusher.py`, computed from the ant's
//! own observation (docs/observation.md) instead of MuJoCo's state:
//!
//! A trot with a heading: the diagonal pairs of legs (front_left with back_right, front_right with
//! back_left) swing in antiphase, a stride every `PERIOD` env steps. Each hip follows
//! `HIP_SWING * w * sin(phase)`, where `w` (in -1..1) is how much that hip's swing moves the torso
//! along the heading: a hip about the vertical moves its foot across its leg, along `z x d` for the
//! leg's diagonal `d`. Each ankle follows `ANKLE_MID + ANKLE_SWING * cos(phase + LAG)`, bent
//! downward. The heading is the vector to the opponent's torso (observation 29-31) turned into the
//! torso's own frame by its orientation (observation 3-6), read again every step, so the walk
//! steers. A PD law drives the 8 hinges (observation 7-14, velocities 21-28) to their targets,
//! clipped to the ant's control range [-1, 1].
//!
//! The observation holds all the reference reads: the vector between the torsos, the torso's
//! orientation and the hinges' angles and velocities, as f32. The right ant's values are mirrored,
//! and the turn cancels in the heading (both the vector and the orientation are given in the
//! turned frame), so either side plays the same law. The stride's phase is the one thing the
//! observation lacks (it has no time feature): the pusher counts its env steps in its state slot,
//! from 0 at each episode's start, as the reference's `step` does.

use std::f64::consts::{PI, SQRT_2};

use crate::SimError;
use crate::model::SportModel;
use crate::opponent::{Policy, PolicyState};
use crate::rng::Rng;

const HIP_SWING: f64 = 0.3; // radians
const ANKLE_MID: f64 = 50.0 * PI / 180.0;
const ANKLE_SWING: f64 = 10.0 * PI / 180.0;
/// Env steps a stride.
const PERIOD: f64 = 10.0;
const LAG: f64 = PI / 2.0;
/// Control per radian.
const KP: f64 = 2.0;
/// Control per radian/s.
const KD: f64 = 0.2;
/// The ant's control range, every motor's (`sim/models/sumo.xml`).
const CTRL: [f64; 2] = [-1.0, 1.0];

/// Each leg in action order: its diagonal (the signs of x and y in the ant's frame, the ant facing
/// +x), the sign that bends its ankle downward (its range's), and its trot pair's half-stride.
const LEGS: [([f64; 2], f64, f64); 4] = [
    ([1.0, 1.0], -1.0, 0.0),  // front_left
    ([1.0, -1.0], 1.0, 1.0),  // front_right
    ([-1.0, 1.0], -1.0, 1.0), // back_left
    ([-1.0, -1.0], 1.0, 0.0), // back_right
];

/// Where the law reads sumo's 32 values (docs/observation.md).
const QUAT: usize = 3;
const HINGES: usize = 7;
const HINGE_VELOCITIES: usize = 21;
const TO_OPPONENT: usize = 29;
/// The ant's observation and action sizes.
const OBS: usize = 32;
const ACT: usize = 8;
/// The bodies the pusher is written for: sumo's (`crate::PlayerModel::name`).
const BODIES: &str = "ant";
/// What it plays, as its refusal says it (the names and sizes above).
const PLAYS: &str = "the `ant` of sumo (32 observations, 8 controls)";

/// Sumo's scripted pusher (the module's doc).
#[derive(Debug)]
pub struct Pusher;

impl Pusher {
    /// The 8 controls at env step `step` of the episode.
    fn controls(obs: &[f32], step: f64, out: &mut [f64]) {
        let o = |k: usize| f64::from(obs[k]);
        let heading = [o(TO_OPPONENT), o(TO_OPPONENT + 1), o(TO_OPPONENT + 2)];
        let own = into_own_frame([o(QUAT), o(QUAT + 1), o(QUAT + 2), o(QUAT + 3)], heading);
        let norm = own[0].hypot(own[1]).max(1e-9);
        for (leg, (d, down, pair)) in LEGS.iter().enumerate() {
            // z x d, d the leg's unit diagonal.
            let across = [-d[1] / SQRT_2, d[0] / SQRT_2];
            let w = ((across[0] * own[0] + across[1] * own[1]) / norm * SQRT_2).clamp(-1.0, 1.0);
            let phase = 2.0 * PI * step / PERIOD + PI * pair;
            let targets = [
                HIP_SWING * w * phase.sin(),
                down * (ANKLE_MID + ANKLE_SWING * (phase + LAG).cos()),
            ];
            for (j, target) in targets.into_iter().enumerate() {
                let k = 2 * leg + j;
                let error = target - o(HINGES + k);
                out[k] = (KP * error - KD * o(HINGE_VELOCITIES + k)).clamp(CTRL[0], CTRL[1]);
            }
        }
    }
}

/// `v` (world axes) in the frame of the unit quaternion `q` (w, x, y, z): R(q)ᵀ v, with q
/// normalised first (the observation's is rounded to f32).
fn into_own_frame(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    let [w, x, y, z] = q.map(|c| c / n);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    [0, 1, 2].map(|i| r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2])
}

impl Policy for Pusher {
    fn name(&self) -> &str {
        "pusher"
    }
    /// Only sumo's ant: the law reads the ant's observation by its places and drives its 8 hinges.
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        let (obs, act) = (model.obs_size(), model.action_size());
        if model.player.name == BODIES && (obs, act) == (OBS, ACT) {
            return Ok(());
        }
        Err(SimError::PolicyBodies {
            policy: self.name().to_string(),
            plays: PLAYS,
            sport: model.sport.clone(),
            sport_player: format!(
                "a `{}` ({obs} observations, {act} controls)",
                model.player.name
            ),
        })
    }
    /// Without a state slot every step is an episode's first (the stride's phase 0).
    fn act(&self, obs: &[f32], _: &mut Rng, out: &mut [f64]) {
        Self::controls(obs, 0.0, out);
    }
    /// One slot: the env steps played in the episode so far, the stride's clock.
    fn state_size(&self) -> usize {
        1
    }
    fn reset(&self, _obs: &[f32], state: &mut PolicyState) {
        state.slot[0] = 0.0;
    }
    fn act_one(&self, obs: &[f32], state: &mut PolicyState, out: &mut [f64]) {
        Self::controls(obs, state.slot[0], out);
        state.slot[0] += 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_own_frame_turns_with_the_torso() {
        // Unturned: world axes. Turned by pi/2 about z: world +y is the torso's +x.
        assert_eq!(
            into_own_frame([1.0, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0]),
            [1.0, 2.0, 3.0]
        );
        let h = (PI / 4.0).cos();
        let v = into_own_frame([h, 0.0, 0.0, h], [0.0, 1.0, 0.0]);
        assert!((v[0] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12, "{v:?}");
    }
}
