//! Built-in opponents: policies that run inside the engine, from a player's own observation to its
//! controls, with no Python per step. `stationary` is the paper's first-stage opponent; `random`,
//! `lunge` and `retreat` serve tests and as rating anchors; `pusher` is sumo's scripted ant
//! (`pusher.rs`). `stationary` and `random` play every sport, the others their own.

mod pusher;

use std::sync::Arc;

use rand::Rng as _;

use crate::actor;
use crate::layout::{FENCER_NJ, ObservationKind};
use crate::model::{FENCING_CONTROL_RANGE as FENCING_RANGE, SportModel};
use crate::observation::{FENCING_OBS_SIZE, QPOS};
use crate::rng::Rng;

/// Something that picks a fencer's controls from its observation.
///
/// The engine calls `act_batch` once per step for each run of consecutive envs of a thread's share
/// that this policy plays, so a network can evaluate the whole run as one matrix product. A policy
/// that remembers something between steps (an options policy's current option, a recurrent state)
/// keeps it in each env's `PolicyState::slot`, sized by `state_size`, and sets it in `reset`.
/// Results must depend only on each env's own observation and state: never on the run's length or
/// the env's place in it (so they do not depend on the number of threads or the batch size).
///
/// An observation holds the sport model's `obs_size` values and an action its `action_size`; a batch
/// asks `check_fits` once, when a policy is given a side, so the step loop never meets a row of
/// another size.
pub trait Policy: Send + Sync + std::fmt::Debug {
    /// The name reported in every step's info.
    fn name(&self) -> &str;
    /// Whether the policy can play a player of `model`: an error naming both layouts where it was
    /// made for another (a network of other sizes, a built-in written for fencers). The default
    /// plays any layout.
    fn check_fits(&self, _model: &SportModel) -> Result<(), crate::SimError> {
        Ok(())
    }
    /// The policy as it plays `model`'s players, where it depends on the model beyond its sizes
    /// (`random` draws from each motor's control range): `None` for one that plays as it is, as
    /// most do. The engine asks once, after `check_fits`, when a policy is given a side
    /// (`crate::Player::fitted`).
    fn for_model(&self, _model: &SportModel) -> Option<Arc<dyn Policy>> {
        None
    }
    /// The observation and action sizes the policy was made for, where it has its own (a network's
    /// input and output); `None` for one that plays whatever sizes it is given.
    fn sizes(&self) -> Option<(usize, usize)> {
        None
    }
    /// One step's controls without memory between steps. `rng` is the policy's own stream, seeded per
    /// env and episode.
    fn act(&self, obs: &[f32], rng: &mut Rng, out: &mut [f64]);
    /// How many values of per-env state (`PolicyState::slot`) the policy keeps; 0 for none.
    fn state_size(&self) -> usize {
        0
    }
    /// Called at every episode start, after `state.rng` is seeded for the episode and before its first
    /// step, with the fencer's first observation: sets `state.slot` (drawing from `state.rng` if need be).
    fn reset(&self, _obs: &[f32], _state: &mut PolicyState) {}
    /// One step's controls for one env, with its state.
    fn act_one(&self, obs: &[f32], state: &mut PolicyState, out: &mut [f64]) {
        self.act(obs, &mut state.rng, out);
    }
    /// One step for a run of envs: `obs` and `out` hold one row per state, row k of each belonging
    /// to the same env. Each row must come out exactly as `act_one` would give it.
    fn act_batch(&self, obs: &[f32], states: &mut [PolicyState], out: &mut [f64]) {
        let n = states.len();
        if n == 0 {
            return;
        }
        let (o, a) = (obs.len() / n, out.len() / n);
        for ((o, s), a) in obs
            .chunks_exact(o)
            .zip(states.iter_mut())
            .zip(out.chunks_exact_mut(a))
        {
            self.act_one(o, s, a);
        }
    }
}

/// What a policy keeps per env: its random stream, seeded per (seed, env index, episode, side) at
/// every episode start, and the state it declared with `state_size`.
#[derive(Debug, Clone)]
pub struct PolicyState {
    pub rng: Rng,
    pub slot: Vec<f64>,
}

/// The names of the built-in opponents.
pub const BUILT_IN: [&str; 5] = ["stationary", "random", "lunge", "retreat", "pusher"];

/// An opponent by what a user names: a built-in opponent's name, or the path of an actor file (an
/// exported SB3 checkpoint, see docs/checkpoints.md): one ending in `.piste-actor`, or any file that
/// starts with the actor magic tag. (Every place that takes an opponent, the command line, the
/// Python APIs and the shared-memory server, resolves it here.) Each call loads the file afresh;
/// callers share the returned Arc among their envs.
pub fn resolve(name: &str) -> Result<std::sync::Arc<dyn Policy>, crate::SimError> {
    if let Some(p) = built_in(name) {
        return Ok(p);
    }
    let path = std::path::Path::new(name);
    if actor::is_options_file(path) {
        return Ok(std::sync::Arc::new(actor::OptionsPolicy::load(path)?));
    }
    if name.ends_with(actor::SUFFIX) || actor::has_magic(path) {
        return Ok(std::sync::Arc::new(actor::ActorPolicy::load(path)?));
    }
    if name.ends_with(".zip") && path.is_file() {
        return Err(crate::SimError::Sb3Checkpoint { name: name.into() });
    }
    Err(crate::SimError::UnknownOpponent {
        name: name.into(),
        suggestion: piste_rules::closest(name, BUILT_IN.iter().copied()).map(String::from),
        known: &BUILT_IN,
        suffix: actor::SUFFIX,
    })
}

/// An opponent as `resolve` gives it, playing sampled when `sampled`: an actor file's player draws
/// its controls from its action distribution (`crate::actor::Distribution`), an options (DAC) file's player
/// samples its options and terminations. The `String` says why a player asked to sample cannot (a
/// built-in opponent, an actor without a distribution): it then plays as `resolve` gives it. With
/// `sampled` false this is `resolve`.
pub fn resolve_mode(
    name: &str,
    sampled: bool,
) -> Result<(std::sync::Arc<dyn Policy>, Option<String>), crate::SimError> {
    if !sampled {
        return resolve(name).map(|p| (p, None));
    }
    if let Some(p) = built_in(name) {
        let why = format!(
            "`{name}` is a built-in opponent with no action distribution: it plays as always"
        );
        return Ok((p, Some(why)));
    }
    let path = std::path::Path::new(name);
    if actor::is_options_file(path) {
        let p = actor::OptionsPolicy::load_sampled(path)?;
        return Ok((std::sync::Arc::new(p), None));
    }
    if name.ends_with(actor::SUFFIX) || actor::has_magic(path) {
        let (p, why) = actor::ActorPolicy::load_sampled(path)?;
        return Ok((
            std::sync::Arc::new(p),
            why.map(|w| format!("{}: {w}; it plays deterministically", p_name(name))),
        ));
    }
    resolve(name).map(|p| (p, None))
}

fn p_name(name: &str) -> String {
    std::path::Path::new(name)
        .file_name()
        .map_or_else(|| name.to_string(), |f| f.to_string_lossy().into_owned())
}

/// A built-in opponent by name.
pub fn built_in(name: &str) -> Option<std::sync::Arc<dyn Policy>> {
    Some(match name {
        "stationary" => std::sync::Arc::new(Stationary),
        "random" => std::sync::Arc::new(Random::fencing()),
        "lunge" => std::sync::Arc::new(Lunge),
        "retreat" => std::sync::Arc::new(Retreat),
        "pusher" => std::sync::Arc::new(pusher::Pusher),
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
    fn act(&self, _: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
    }
}

/// Uniform controls over each motor's whole control range, drawn afresh each step, motor after
/// motor. As `built_in` makes it, it draws from fencing's range, [-2, 2] for every motor; given a
/// side of a sport with other ranges (sumo's [-1, 1]), the engine plays it as made for that sport's
/// (`Policy::for_model`).
#[derive(Debug)]
pub struct Random {
    /// Each motor's (low, high), in action order; `None`: fencing's [-2, 2] for every motor.
    bounds: Option<Vec<[f64; 2]>>,
}

impl Random {
    /// Drawing from fencing's range.
    pub fn fencing() -> Random {
        Random { bounds: None }
    }

    /// Drawing from `model`'s control ranges.
    pub fn for_ranges_of(model: &SportModel) -> Random {
        let b = model.action_bounds();
        Random {
            bounds: (!b.iter().all(|r| *r == FENCING_RANGE)).then(|| b.to_vec()),
        }
    }
}

impl Policy for Random {
    fn name(&self) -> &str {
        "random"
    }
    fn for_model(&self, model: &SportModel) -> Option<Arc<dyn Policy>> {
        let fitted = Random::for_ranges_of(model);
        (fitted.bounds != self.bounds).then(|| Arc::new(fitted) as Arc<dyn Policy>)
    }
    fn act(&self, _: &[f32], rng: &mut Rng, out: &mut [f64]) {
        match &self.bounds {
            // Fencing's draws, one per motor, as they always were.
            None => {
                for v in out.iter_mut() {
                    *v = rng.random_range(FENCING_RANGE[0]..=FENCING_RANGE[1]);
                }
            }
            Some(bounds) => {
                for (v, [lo, hi]) in out.iter_mut().zip(bounds) {
                    *v = rng.random_range(*lo..=*hi);
                }
            }
        }
    }
}

/// Advances along the piste, keeping to its middle, with the sword arm turned in and the elbow and
/// wrist flexed towards the opponent's chest: a crude attack that often reaches a stationary opponent,
/// enough to test the referee in the engine and to anchor ratings.
#[derive(Debug)]
pub struct Lunge;

impl Policy for Lunge {
    fn name(&self) -> &str {
        "lunge"
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), crate::SimError> {
        fencers_only(self.name(), model)
    }
    fn act(&self, obs: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
        out[0] = (-4.0 * f64::from(obs[QPOS])).clamp(-2.0, 2.0); // back to the middle of the piste
        out[1] = 2.0; // advance
        out[4] = 1.0; // shoulder turn
        out[5] = 2.0; // upper-arm roll
        out[6] = 2.0; // elbow
        out[8] = 1.0; // wrist
    }
}

/// Backs away along the piste and keeps the arm still.
#[derive(Debug)]
pub struct Retreat;

impl Policy for Retreat {
    fn name(&self) -> &str {
        "retreat"
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), crate::SimError> {
        fencers_only(self.name(), model)
    }
    fn act(&self, _: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
        out[1] = -2.0;
    }
}

/// `lunge` and `retreat` move a fencer's joints by their place in fencing's layout.
fn fencers_only(policy: &str, model: &SportModel) -> Result<(), crate::SimError> {
    if matches!(model.layout.observation, ObservationKind::Fencing { .. }) {
        return Ok(());
    }
    Err(crate::SimError::PolicySizes {
        policy: policy.to_string(),
        obs: FENCING_OBS_SIZE,
        act: FENCER_NJ,
        sport: model.sport.clone(),
        sport_obs: model.obs_size(),
        sport_act: model.action_size(),
    })
}
