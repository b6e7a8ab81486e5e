//! Actor files as opponents (`crate::opponent::Policy`): the engine's observation to a player's
//! controls (fencing: 60 values to 10), from one network (`ActorPolicy`) or an options file
//! (`OptionsPolicy`). A file plays a sport whose layout has its network's sizes; the batch checks
//! that (`Policy::check_fits`) when the file is given a side.

use std::path::Path;

use super::distribution::{NoDistribution, Sampler, standard_normals};
use super::network::Actor;
use super::options::OptionsActor;
use crate::error::{ActorFormatError as F, SimError};
use crate::model::{FENCING_CONTROL_RANGE, PlayerModel, SportModel};
use crate::opponent::{Policy, PolicyState};
use crate::rng::Rng;

/// The name a network loaded from `path` plays under: its file stem.
fn policy_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// The player record of a file's metadata (`"player": {"model", "model_sha256", "obs_size",
/// "action_size"}`), checked against the network's sizes; `None` for a file written before piste
/// recorded it, which plays as a fencer's.
fn player_record(
    path: &Path,
    metadata: &serde_json::Map<String, serde_json::Value>,
    obs: usize,
    act: usize,
) -> Result<Option<PlayerModel>, SimError> {
    let Some(record) = metadata.get("player") else {
        return Ok(None);
    };
    let bad = |detail: String| SimError::Actor {
        path: path.display().to_string(),
        source: F::PlayerRecord { detail },
    };
    let text = |key: &str| {
        record
            .get(key)
            .and_then(|v| v.as_str())
            .map(str::to_string)
            .ok_or_else(|| bad(format!("has no text `{key}`")))
    };
    let size = |key: &str| {
        record
            .get(key)
            .and_then(|v| v.as_u64())
            .ok_or_else(|| bad(format!("has no whole number `{key}`")))
    };
    let (name, sha256) = (text("model")?, text("model_sha256")?);
    let (o, a) = (size("obs_size")?, size("action_size")?);
    if (o, a) != (obs as u64, act as u64) {
        return Err(bad(format!(
            "says {o} observations and {a} controls; the network maps {obs} to {act}"
        )));
    }
    Ok(Some(PlayerModel { name, sha256 }))
}

/// Whether a network of `obs` observations in and `act` controls out, loaded from `path`, whose
/// player was trained on `player` (`None`: a file without the record, a fencer's), fits a player of
/// `model`: an error naming the file and both layouts, or both models, where it does not.
///
/// A model file's record is the file's sha256, which covers its motors' control ranges. The fencer's
/// covers its bodies and motors (`PlayerModel::fencer`) but not the range the arena gives them, so a
/// fencer's file is also refused where the range is not fencing's (a variant built with
/// `SportModel::from_xml`): it was trained to act in [-2, 2].
fn check_sizes(
    path: &str,
    obs: usize,
    act: usize,
    player: Option<&PlayerModel>,
    model: &SportModel,
) -> Result<(), SimError> {
    let err = |source| {
        Err(SimError::Actor {
            path: path.to_string(),
            source,
        })
    };
    if (obs, act) != (model.obs_size(), model.action_size()) {
        return err(F::WrongSizes {
            obs,
            act,
            sport: model.sport.clone(),
            sport_obs: model.obs_size(),
            sport_act: model.action_size(),
        });
    }
    let fencer = PlayerModel::fencer();
    // An unrecorded file is a fencer's, whichever version of it.
    let unrecorded_fencer = player.is_none() && model.player.name == fencer.name;
    let player = player.unwrap_or(&fencer);
    if !unrecorded_fencer && *player != model.player {
        return err(F::OtherModel {
            file: Box::new(player.clone()),
            sport: model.sport.clone(),
            sport_player: Box::new(model.player.clone()),
        });
    }
    let bounds = model.action_bounds();
    if player.name == fencer.name && bounds.iter().any(|b| *b != FENCING_CONTROL_RANGE) {
        return err(F::OtherRange {
            sport: model.sport.clone(),
            bounds: bounds.to_vec(),
        });
    }
    Ok(())
}

/// What a policy loaded from a file is, whatever its network: the name it plays under, its file, the
/// player it was trained as and its sizes, from which it is checked against a sport's players.
#[derive(Debug)]
struct PolicyFile {
    name: String,
    path: String,
    player: Option<PlayerModel>,
    obs: usize,
    act: usize,
}

impl PolicyFile {
    fn read(
        path: &Path,
        metadata: &serde_json::Map<String, serde_json::Value>,
        obs: usize,
        act: usize,
    ) -> Result<PolicyFile, SimError> {
        Ok(PolicyFile {
            name: policy_name(path),
            path: path.display().to_string(),
            player: player_record(path, metadata, obs, act)?,
            obs,
            act,
        })
    }

    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        check_sizes(&self.path, self.obs, self.act, self.player.as_ref(), model)
    }
}

/// An actor file as an opponent: the engine's observation to the player's controls (fencing: 60
/// values to 10). A sampled player (`load_sampled`) draws its controls from the file's action
/// distribution.
#[derive(Debug)]
pub struct ActorPolicy {
    file: PolicyFile,
    actor: Actor,
    sampler: Option<Sampler>,
}

impl ActorPolicy {
    /// Loads an actor file; whether it fits a sport's players is `Policy::check_fits`.
    pub fn load(path: &Path) -> Result<ActorPolicy, SimError> {
        let actor = Actor::load(path)?;
        Ok(ActorPolicy {
            file: PolicyFile::read(path, &actor.metadata, actor.obs_dim, actor.act_dim)?,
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
        &self.file.name
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        self.file.check_fits(model)
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.file.obs, self.file.act))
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
    file: PolicyFile,
    actor: OptionsActor,
}

impl OptionsPolicy {
    /// Loads an options file; whether it fits a sport's players is `Policy::check_fits`.
    pub fn load(path: &Path) -> Result<OptionsPolicy, SimError> {
        let actor = OptionsActor::load(path)?;
        Ok(OptionsPolicy {
            file: PolicyFile::read(path, &actor.metadata, actor.obs_dim, actor.act_dim)?,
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
        &self.file.name
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        self.file.check_fits(model)
    }
    fn sizes(&self) -> Option<(usize, usize)> {
        Some((self.file.obs, self.file.act))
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
