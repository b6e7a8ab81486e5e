//! The start's own draws (a rule file's `start turn` and `start velocity noise`, see
//! `piste_rules::StartDecl`): the turn of the model's start about the vertical axis through the
//! centre, and the Gaussian velocity noise.

use rand::Rng as _;

use piste_rules::{Params, RuleSet};

use crate::error::SimError;
use crate::layout::ObservationKind;
use crate::model::SportModel;
use crate::rng::Rng;

/// A rule file's `start turn` under a match's parameters: the range in degrees and where each
/// player's root is turned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    /// The index of each player's root free joint in its position coordinates.
    pub roots: [usize; 2],
    pub lo: f64,
    pub hi: f64,
}

impl Turn {
    /// The rules' turn with its bounds read under `params`; `None` where the rules declare none. A
    /// range the overrides reverse or widen past a full turn, or a model without free roots, is an
    /// error.
    pub fn resolve(
        rules: &RuleSet,
        params: &Params,
        model: &SportModel,
    ) -> Result<Option<Turn>, SimError> {
        let Some([lo, hi]) = &rules.start().turn_degrees else {
            return Ok(None);
        };
        let (lo, hi) = (lo.degrees(params), hi.degrees(params));
        let problem = piste_rules::turn_range_problem(lo, hi);
        let roots = free_roots(model);
        if problem.is_some() || roots.is_none() {
            return Err(SimError::StartTurn {
                sport: model.sport.clone(),
                problem: problem
                    .unwrap_or_else(|| "its players have no free root joint to turn".to_string()),
            });
        }
        Ok(roots.map(|roots| Turn { roots, lo, hi }))
    }

    /// This episode's turn, in radians, from U(lo, hi) degrees (`lo` itself where the range is one
    /// angle, which draws nothing).
    pub fn draw(&self, rng: &mut Rng) -> f64 {
        draw_turn(rng, self.lo, self.hi)
    }
}

/// Each player's free root joint: its index in the player's position coordinates; `None` where a
/// player's root has none (the fencer, on its slides).
pub fn free_roots(model: &SportModel) -> Option<[usize; 2]> {
    match &model.layout.observation {
        ObservationKind::ModelFile { roots } => Some([roots[0].free?.0, roots[1].free?.0]),
        ObservationKind::Fencing { .. } => None,
    }
}

/// A turn drawn from U(lo, hi) degrees, in radians (`lo` itself where the range is one angle).
pub fn draw_turn(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    let degrees = if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    };
    degrees.to_radians()
}

/// A draw from N(0, 1) by Box and Muller's transform, from two uniform draws: no distribution crate,
/// and every draw takes the same two numbers from the stream.
pub fn standard_normal(rng: &mut Rng) -> f64 {
    // 1 - U(0, 1) lies in (0, 1], so its logarithm is finite.
    let u1 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A free joint's 7 positions (x, y, z, then the quaternion w, x, y, z) turned by `angle` radians
/// about the vertical axis through the world's origin: the place turned about the centre, the
/// orientation turned by the same angle, so that both players keep facing each other.
pub fn turn_root(free: &[f64], angle: f64) -> [f64; 7] {
    let (s, c) = angle.sin_cos();
    let (x, y) = (free[0], free[1]);
    // The turn's quaternion (cos a/2, 0, 0, sin a/2) times the orientation's.
    let (sh, ch) = (angle / 2.0).sin_cos();
    let [w, qx, qy, qz] = [free[3], free[4], free[5], free[6]];
    [
        x * c - y * s,
        x * s + y * c,
        free[2],
        ch * w - sh * qz,
        ch * qx - sh * qy,
        ch * qy + sh * qx,
        ch * qz + sh * w,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quarter_turn_moves_x_to_y_and_turns_the_heading() {
        let t = turn_root(
            &[1.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0],
            std::f64::consts::FRAC_PI_2,
        );
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let want = [0.0, 1.0, 0.5, h, 0.0, 0.0, h];
        for (a, b) in t.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
    }

    #[test]
    fn normal_draws_have_the_moments_of_n01() {
        let mut rng = crate::rng::episode_rng(3, 0, 0, crate::rng::Stream::StartNoise);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }
}
