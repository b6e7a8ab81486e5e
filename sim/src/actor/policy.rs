//! Actor files as opponents (`crate::opponent::Policy`): the engine's observation to a player's
//! controls (fencing: 60 values to 10), from one network (`ActorPolicy`) or an options file
//! (`OptionsPolicy`). A file plays a sport whose layout has its network's sizes; the batch checks
//! that (`Policy::check_fits`) when the file is given a side.

use std::path::Path;

use super::distribution::{NoDistribution, Sampler, standard_normals};
use super::network::Actor;
use super::options::OptionsActor;
use crate::error::{ActorFormatError as F, SimError};
use crate::model::SportModel;
use crate::opponent::{Policy, PolicyState};
use crate::rng::Rng;

/// The name a network loaded from `path` plays under: its file stem.
fn policy_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Whether a network of `obs` observations in and `act` controls out, loaded from `path`, fits a
/// player of `model`: an error naming the file and both layouts where it does not.
fn check_sizes(path: &str, obs: usize, act: usize, model: &SportModel) -> Result<(), SimError> {
    if (obs, act) == (model.obs_size(), model.action_size()) {
        return Ok(());
    }
    Err(SimError::Actor {
        path: path.to_string(),
        source: F::WrongSizes {
            obs,
            act,
            sport: model.sport.clone(),
            sport_obs: model.obs_size(),
            sport_act: model.action_size(),
        },
    })
}

/// An actor file as an opponent: the engine's observation to the player's controls (fencing: 60
/// values to 10). A sampled player (`load_sampled`) draws its controls from the file's action
/// distribution.
#[derive(Debug)]
pub struct ActorPolicy {
    name: String,
    path: String,
    actor: Actor,
    sampler: Option<Sampler>,
}

impl ActorPolicy {
    /// Loads an actor file; whether it fits a sport's players is `Policy::check_fits`.
    pub fn load(path: &Path) -> Result<ActorPolicy, SimError> {
        let actor = Actor::load(path)?;
        Ok(ActorPolicy {
            name: policy_name(path),
            path: path.display().to_string(),
            actor,
            sampler: None,
        })
    }

    /// Loads an actor file to play sampled: its controls are drawn from its action distribution.
    /// A file without one plays deterministically, and the second value says why (None: it samples).
    pub fn load_sampled(path: &Path) -> Result<(ActorPolicy, Option<NoDistribution>), SimError> {
        let mut p = ActorPolicy::load(path)?;
        let why = Sampler::new(&p.actor).map(|s| p.sampler = Some(s)).err();
        Ok((p, why))
    }

    /// Whether the player draws its controls from its distribution.
    pub fn is_sampled(&self) -> bool {
        self.sampler.is_some()
    }

    pub fn actor(&self) -> &Actor {
        &self.actor
    }
}

impl Policy for ActorPolicy {
    fn name(&self) -> &str {
        &self.name
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        check_sizes(&self.path, self.actor.obs_dim, self.actor.act_dim, model)
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.actor.obs_dim, self.actor.act_dim))
    }
    fn act(&self, obs: &[f32], rng: &mut Rng, out: &mut [f64]) {
        match &self.sampler {
            Some(s) => s.sample_rows(obs, 1, out, |_, eps| standard_normals(rng, eps)),
            None => self.actor.forward(obs, out),
        }
    }
    fn act_batch(&self, obs: &[f32], states: &mut [PolicyState], out: &mut [f64]) {
        let rows = states.len();
        match &self.sampler {
            // Each env draws from its own stream, so its controls do not depend on the batch.
            Some(s) => s.sample_rows(obs, rows, out, |k, eps| {
                standard_normals(&mut states[k].rng, eps)
            }),
            None => self.actor.forward_rows(obs, rows, out),
        }
    }
}

/// The state slot's value before an episode's first option is drawn.
const NO_OPTION: f64 = -1.0;

/// An options file as an opponent: the observation in, the controls out, the option kept per env.
#[derive(Debug)]
pub struct OptionsPolicy {
    name: String,
    path: String,
    actor: OptionsActor,
}

impl OptionsPolicy {
    /// Loads an options file; whether it fits a sport's players is `Policy::check_fits`.
    pub fn load(path: &Path) -> Result<OptionsPolicy, SimError> {
        let actor = OptionsActor::load(path)?;
        Ok(OptionsPolicy {
            name: policy_name(path),
            path: path.display().to_string(),
            actor,
        })
    }

    /// Loads an options file to play sampled: options and terminations are drawn from the engine's
    /// seeded policy stream whatever choice the file declares (each option's action stays its mean:
    /// the file holds no intra-option standard deviation).
    pub fn load_sampled(path: &Path) -> Result<OptionsPolicy, SimError> {
        let p = OptionsPolicy::load(path)?;
        Ok(OptionsPolicy {
            actor: p.actor.sampled(),
            ..p
        })
    }

    pub fn actor(&self) -> &OptionsActor {
        &self.actor
    }
}

impl Policy for OptionsPolicy {
    fn name(&self) -> &str {
        &self.name
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        check_sizes(&self.path, self.actor.obs_dim, self.actor.act_dim, model)
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.actor.obs_dim, self.actor.act_dim))
    }
    /// Without a state slot every step is an episode's first (the master policy's choice).
    fn act(&self, obs: &[f32], rng: &mut Rng, out: &mut [f64]) {
        self.actor.step(obs, rng, &mut None, out);
    }
    /// One slot: the current option, or a negative value before the episode's first step.
    fn state_size(&self) -> usize {
        1
    }
    fn reset(&self, _obs: &[f32], state: &mut PolicyState) {
        state.slot[0] = NO_OPTION;
    }
    fn act_one(&self, obs: &[f32], state: &mut PolicyState, out: &mut [f64]) {
        let mut option = (state.slot[0] >= 0.0).then_some(state.slot[0] as u32);
        self.actor.step(obs, &mut state.rng, &mut option, out);
        state.slot[0] = option.map_or(NO_OPTION, f64::from);
    }
}
