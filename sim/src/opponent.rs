//! Built-in opponents: policies that run inside the engine, from a fencer's own observation to its
//! controls, with no Python per step. `stationary` is the paper's first-stage opponent; `random`,
//! `lunge` and `retreat` serve tests and as rating anchors.

use rand::Rng as _;

use crate::layout::NJ;
use crate::observation::{OBS_SIZE, TIP_TO_OPPONENT};
use crate::rng::Rng;

/// Something that picks a fencer's controls from its observation.
pub trait Policy: Send + Sync + std::fmt::Debug {
    /// The name reported in every step's info.
    fn name(&self) -> &str;
    /// This step's controls. `rng` is the policy's own stream, seeded per env and episode.
    fn act(&self, obs: &[f32; OBS_SIZE], rng: &mut Rng, out: &mut [f64; NJ]);
}

/// The names of the built-in opponents.
pub const BUILT_IN: [&str; 4] = ["stationary", "random", "lunge", "retreat"];

/// A built-in opponent by name.
pub fn built_in(name: &str) -> Option<std::sync::Arc<dyn Policy>> {
    Some(match name {
        "stationary" => std::sync::Arc::new(Stationary),
        "random" => std::sync::Arc::new(Random),
        "lunge" => std::sync::Arc::new(Lunge),
        "retreat" => std::sync::Arc::new(Retreat),
        _ => return None,
    })
}

/// Zero controls: with gravity off the fencer stays where it is unless pushed.
#[derive(Debug)]
pub struct Stationary;

impl Policy for Stationary {
    fn name(&self) -> &str {
        "stationary"
    }
    fn act(&self, _: &[f32; OBS_SIZE], _: &mut Rng, out: &mut [f64; NJ]) {
        *out = [0.0; NJ];
    }
}

/// Uniform controls over the whole control range (±2), drawn afresh each step.
#[derive(Debug)]
pub struct Random;

impl Policy for Random {
    fn name(&self) -> &str {
        "random"
    }
    fn act(&self, _: &[f32; OBS_SIZE], rng: &mut Rng, out: &mut [f64; NJ]) {
        for v in out.iter_mut() {
            *v = rng.random_range(-2.0..=2.0);
        }
    }
}

/// Advances along the piste and extends the sword arm towards the opponent's chest: a crude attack
/// that scores against a stationary opponent often enough to test the referee in the engine.
#[derive(Debug)]
pub struct Lunge;

impl Policy for Lunge {
    fn name(&self) -> &str {
        "lunge"
    }
    fn act(&self, obs: &[f32; OBS_SIZE], _: &mut Rng, out: &mut [f64; NJ]) {
        // The vector from own tip to the opponent's stomach (target0), in own frame.
        let at = TIP_TO_OPPONENT + 6;
        let (dx, dy) = (f64::from(obs[at]), f64::from(obs[at + 1]));
        *out = [0.0; NJ];
        out[0] = (4.0 * dx).clamp(-2.0, 2.0); // line up across the piste
        out[1] = if dy > 0.05 { 2.0 } else { 0.0 }; // advance while the target is ahead
        out[3] = 1.0; // raise the arm
        out[6] = -1.0; // straighten the elbow
    }
}

/// Backs away along the piste and keeps the arm still.
#[derive(Debug)]
pub struct Retreat;

impl Policy for Retreat {
    fn name(&self) -> &str {
        "retreat"
    }
    fn act(&self, _: &[f32; OBS_SIZE], _: &mut Rng, out: &mut [f64; NJ]) {
        *out = [0.0; NJ];
        out[1] = -2.0;
    }
}
