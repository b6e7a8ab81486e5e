//! Options opponents: an exported DAC checkpoint (`piste.dac.export_dac`) played by the engine. The
//! file is version 3 of the actor format (docs/checkpoints.md): a header naming the option count and
//! how options are chosen, then its networks, each a complete version-1 actor file that `actor.rs`
//! parses and evaluates (the observation normaliser, the master policy's logits, one termination and
//! one intra-option mean per option). Version-1 files load as before through `actor::ActorPolicy`.
//!
//! Each step, per env: at an episode start (no option yet) the option is the master policy's
//! choice; afterwards the option carried in terminates with probability beta_o(s) and a terminated
//! option is replaced by the master's choice. Deterministic files choose by argmax and terminate where
//! beta >= 0.5, as `DAC.predict(deterministic=True)`; sampling files draw both from the engine's seeded
//! per-episode policy stream. The action is the chosen option's mean action.

use std::io::Read as _;
use std::path::Path;

use rand::Rng as _;
use sha2::{Digest, Sha256};

use crate::actor::{Actor, MAGIC, MAX_FILE_BYTES, MAX_METADATA_BYTES, Reader};
use crate::error::{ActorFormatError as F, SimError};
use crate::layout::NJ;
use crate::observation::OBS_SIZE;
use crate::opponent::{Policy, PolicyState};
use crate::rng::Rng;

/// The actor format version of options files.
pub const FORMAT_VERSION: u32 = 3;
/// At most this many options.
pub const MAX_OPTIONS: usize = 64;
const CHECKSUM_BYTES: usize = 32;
/// The state slot's value before an episode's first option is drawn.
const NO_OPTION: f64 = -1.0;

/// How an options file chooses options.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// argmax of the master policy, termination where beta >= 0.5 (what `predict(deterministic=True)` does).
    Deterministic,
    /// Draws from the master policy and the terminations, from the engine's seeded policy stream.
    Sampled,
}

/// A parsed options file.
#[derive(Debug, Clone)]
pub struct OptionsActor {
    pub obs_dim: usize,
    pub act_dim: usize,
    pub choice: Choice,
    /// obs -> the clipped, normalised observation the other networks read.
    pub normaliser: Actor,
    /// normalised obs -> the master policy's K logits.
    pub master: Actor,
    /// Per option: normalised obs -> beta_o (one value in [0, 1]).
    pub terminations: Vec<Actor>,
    /// Per option: normalised obs -> the option's mean action, mapped to the action bounds.
    pub options: Vec<Actor>,
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

/// Whether `path` is a regular file starting with the actor magic tag and version 2 (reads 12 bytes).
pub fn is_options_file(path: &Path) -> bool {
    let mut head = [0u8; 12];
    path.is_file()
        && std::fs::File::open(path)
            .and_then(|mut f| f.read_exact(&mut head))
            .is_ok()
        && &head[..8] == MAGIC
        && u32::from_le_bytes([head[8], head[9], head[10], head[11]]) == FORMAT_VERSION
}

// The actor file's byte reader, with the one read an options file adds.
impl Reader<'_> {
    /// One embedded version-1 actor file, checked to map `n_in` values to `n_out`.
    fn network(&mut self, what: &str, n_in: usize, n_out: usize) -> Result<Actor, F> {
        let len = self.u32(&format!("{what}'s length"))? as usize;
        let at = self.at;
        let a = Actor::parse(self.take(len, what)?).map_err(|e| F::Network {
            field: what.to_string(),
            at,
            source: Box::new(e),
        })?;
        if a.obs_dim != n_in || a.act_dim != n_out {
            return Err(F::NetworkShape {
                field: what.to_string(),
                found_in: a.obs_dim,
                found_out: a.act_dim,
                expected_in: n_in,
                expected_out: n_out,
            });
        }
        Ok(a)
    }
}

impl OptionsActor {
    /// Reads and checks an options file: every problem is an `SimError::Actor` naming the file.
    pub fn load(path: &Path) -> Result<OptionsActor, SimError> {
        let err = |source: F| SimError::Actor {
            path: path.display().to_string(),
            source,
        };
        let io = |e: std::io::Error| SimError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let len = std::fs::metadata(path).map_err(io)?.len();
        if len > MAX_FILE_BYTES {
            return Err(err(F::TooLarge {
                len,
                max: MAX_FILE_BYTES,
            }));
        }
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
            .map_err(io)?;
        OptionsActor::parse(&bytes).map_err(err)
    }

    /// Parses an options file's bytes; the error says what is wrong and where.
    pub fn parse(bytes: &[u8]) -> Result<OptionsActor, F> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(F::NotAnActor {
                hint: "export a DAC checkpoint with piste.dac.export_dac",
            });
        }
        let mut r = Reader {
            bytes,
            at: MAGIC.len(),
        };
        let version = r.u32("the format version")?;
        if version != FORMAT_VERSION {
            return Err(F::OptionsVersion {
                version,
                expected: FORMAT_VERSION,
            });
        }
        // The checksum first: a damaged file is reported as damaged, whatever byte was hit.
        if bytes.len() < r.at + CHECKSUM_BYTES {
            return Err(F::NoChecksum { len: bytes.len() });
        }
        let body_end = bytes.len() - CHECKSUM_BYTES;
        if Sha256::digest(&bytes[..body_end]).as_slice() != &bytes[body_end..] {
            return Err(F::Checksum);
        }
        let mut r = Reader {
            bytes: &bytes[..body_end],
            at: r.at,
        };
        let meta_len = r.u32("the metadata length")? as usize;
        if meta_len > MAX_METADATA_BYTES {
            return Err(F::MetadataTooLarge {
                len: meta_len,
                max: MAX_METADATA_BYTES,
            });
        }
        let metadata =
            match serde_json::from_slice::<serde_json::Value>(r.take(meta_len, "the metadata")?) {
                Ok(serde_json::Value::Object(m)) => m,
                Ok(_) => return Err(F::MetadataNotObject),
                Err(e) => return Err(F::MetadataJson(e)),
            };
        let obs_dim = r.u32("the observation size")? as usize;
        let act_dim = r.u32("the action size")? as usize;
        let k = r.u32("the option count")? as usize;
        if k == 0 || k > MAX_OPTIONS {
            return Err(F::OptionCount {
                found: k,
                max: MAX_OPTIONS,
            });
        }
        let choice = match r.take(1, "the option choice")?[0] {
            1 => Choice::Deterministic,
            2 => Choice::Sampled,
            found => return Err(F::UnknownChoice { found }),
        };
        let normaliser = r.network("the observation normaliser", obs_dim, obs_dim)?;
        let master = r.network("the master policy", obs_dim, k)?;
        let terminations = (0..k)
            .map(|o| r.network(&format!("option {o}'s termination"), obs_dim, 1))
            .collect::<Result<Vec<_>, _>>()?;
        let options = (0..k)
            .map(|o| r.network(&format!("option {o}'s policy"), obs_dim, act_dim))
            .collect::<Result<Vec<_>, _>>()?;
        if r.at != r.bytes.len() {
            return Err(F::TrailingBytes {
                count: r.bytes.len() - r.at,
                place: "before",
            });
        }
        Ok(OptionsActor {
            obs_dim,
            act_dim,
            choice,
            normaliser,
            master,
            terminations,
            options,
            metadata,
        })
    }

    /// The same file choosing by draws (`Choice::Sampled`), whatever it declares.
    pub fn sampled(self) -> OptionsActor {
        OptionsActor {
            choice: Choice::Sampled,
            ..self
        }
    }

    pub fn n_options(&self) -> usize {
        self.options.len()
    }

    /// One step: updates `option` (drawn afresh when None) and writes the option's mean action into
    /// `out` (`act_dim` values). `rng` is used only by sampling files.
    pub fn step(&self, obs: &[f32], rng: &mut Rng, option: &mut Option<u32>, out: &mut [f64]) {
        let mut normed = vec![0.0f64; self.obs_dim];
        self.normaliser.forward(obs, &mut normed);
        // The networks read float32, as torch does after its float32 normalisation.
        let x: Vec<f32> = normed.iter().map(|v| *v as f32).collect();
        let carried = option.map(|o| o as usize).filter(|&o| o < self.n_options());
        let terminate = match carried {
            None => true,
            Some(o) => {
                let mut beta = [0.0f64];
                self.terminations[o].forward(&x, &mut beta);
                match self.choice {
                    Choice::Deterministic => beta[0] >= 0.5,
                    Choice::Sampled => rng.random::<f64>() < beta[0],
                }
            }
        };
        let chosen = match carried {
            Some(o) if !terminate => o,
            _ => self.master_choice(&x, rng),
        };
        *option = Some(chosen as u32);
        self.options[chosen].forward(&x, out);
    }

    fn master_choice(&self, x: &[f32], rng: &mut Rng) -> usize {
        let mut logits = vec![0.0f64; self.n_options()];
        self.master.forward(x, &mut logits);
        // First maximum on ties, as torch's argmax.
        let best = logits
            .iter()
            .enumerate()
            .fold(0, |b, (i, v)| if *v > logits[b] { i } else { b });
        if self.choice == Choice::Deterministic {
            return best;
        }
        let weights: Vec<f64> = logits.iter().map(|v| (v - logits[best]).exp()).collect();
        let mut u = rng.random::<f64>() * weights.iter().sum::<f64>();
        for (i, w) in weights.iter().enumerate() {
            if u < *w {
                return i;
            }
            u -= w;
        }
        best
    }
}

/// An options file as an opponent: 60 observations in, 10 controls out, the option kept per env.
#[derive(Debug)]
pub struct OptionsPolicy {
    name: String,
    actor: OptionsActor,
}

impl OptionsPolicy {
    pub fn load(path: &Path) -> Result<OptionsPolicy, SimError> {
        let actor = OptionsActor::load(path)?;
        let name = crate::actor::fencer_policy_name(path, actor.obs_dim, actor.act_dim)?;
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

#[cfg(test)]
#[path = "options_actor_tests.rs"]
mod tests;
