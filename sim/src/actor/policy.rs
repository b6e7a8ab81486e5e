//! Actor files as opponents (`crate::opponent::Policy`): the engine's observation (60 values) to a
//! fencer's controls (10), from one network (`ActorPolicy`) or an options file (`OptionsPolicy`).

use std::path::Path;

use super::distribution::{NoDistribution, Sampler, standard_normals};
use super::network::Actor;
use super::options::OptionsActor;
use crate::error::{ActorFormatError as F, SimError};
use crate::layout::NJ;
use crate::observation::OBS_SIZE;
use crate::opponent::{Policy, PolicyState};
use crate::rng::Rng;

/// The name a network loaded from `path` plays under, once it is checked to fit a fencer: 60
/// observations in, 10 controls out.
fn fencer_policy_name(path: &Path, obs_dim: usize, act_dim: usize) -> Result<String, SimError> {
    if obs_dim != OBS_SIZE || act_dim != NJ {
        return Err(SimError::Actor {
            path: path.display().to_string(),
            source: F::NotAFencer {
                obs: obs_dim,
                act: act_dim,
                fencer_obs: OBS_SIZE,
                fencer_act: NJ,
            },
        });
    }
    Ok(path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string()))
}

/// An actor file as an opponent: the engine's observation (60 values) to the fencer's controls (10).
/// A sampled player (`load_sampled`) draws its controls from the file's action distribution.
#[derive(Debug)]
pub struct ActorPolicy {
    name: String,
    actor: Actor,
    sampler: Option<Sampler>,
}

impl ActorPolicy {
    /// Loads an actor file and checks it fits a fencer: 60 observations in, 10 controls out.
    pub fn load(path: &Path) -> Result<ActorPolicy, SimError> {
        let actor = Actor::load(path)?;
        let name = fencer_policy_name(path, actor.obs_dim, actor.act_dim)?;
        Ok(ActorPolicy {
            name,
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
    fn act(&self, obs: &[f32; OBS_SIZE], rng: &mut Rng, out: &mut [f64; NJ]) {
        match &self.sampler {
            Some(s) => s.sample_rows(obs, 1, out, |_, eps| standard_normals(rng, eps)),
            None => self.actor.forward(obs, out),
        }
    }
    fn act_batch(
        &self,
        obs: &[[f32; OBS_SIZE]],
        states: &mut [PolicyState],
        out: &mut [[f64; NJ]],
    ) {
        match &self.sampler {
            // Each env draws from its own stream, so its controls do not depend on the batch.
            Some(s) => s.sample_rows(
                obs.as_flattened(),
                obs.len(),
                out.as_flattened_mut(),
                |k, eps| standard_normals(&mut states[k].rng, eps),
            ),
            None => self
                .actor
                .forward_rows(obs.as_flattened(), obs.len(), out.as_flattened_mut()),
        }
    }
}

/// The state slot's value before an episode's first option is drawn.
const NO_OPTION: f64 = -1.0;

/// An options file as an opponent: 60 observations in, 10 controls out, the option kept per env.
#[derive(Debug)]
pub struct OptionsPolicy {
    name: String,
    actor: OptionsActor,
}

impl OptionsPolicy {
    pub fn load(path: &Path) -> Result<OptionsPolicy, SimError> {
        let actor = OptionsActor::load(path)?;
        let name = fencer_policy_name(path, actor.obs_dim, actor.act_dim)?;
        Ok(OptionsPolicy { name, actor })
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
    /// Without a state slot every step is an episode's first (the master policy's choice).
    fn act(&self, obs: &[f32; OBS_SIZE], rng: &mut Rng, out: &mut [f64; NJ]) {
        self.actor.step(obs, rng, &mut None, out);
    }
    /// One slot: the current option, or a negative value before the episode's first step.
    fn state_size(&self) -> usize {
        1
    }
    fn reset(&self, _obs: &[f32; OBS_SIZE], state: &mut PolicyState) {
        state.slot[0] = NO_OPTION;
    }
    fn act_one(&self, obs: &[f32; OBS_SIZE], state: &mut PolicyState, out: &mut [f64; NJ]) {
        let mut option = (state.slot[0] >= 0.0).then_some(state.slot[0] as u32);
        self.actor.step(obs, &mut state.rng, &mut option, out);
        state.slot[0] = option.map_or(NO_OPTION, f64::from);
    }
}
