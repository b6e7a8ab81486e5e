//! Options files: an exported DAC checkpoint (`piste.dac.export_dac`) played by the engine. The file
//! is version 3 of the actor format (docs/checkpoints.md): a header naming the option count and how
//! options are chosen, then its networks, each a complete network file that `network` parses and
//! evaluates (the exporter writes version 2): the observation normaliser, the master policy's logits,
//! one termination and one intra-option mean per option.
//!
//! Each step, per env: at an episode start (no option yet) the option is the master policy's
//! choice; afterwards the option carried in terminates with probability beta_o(s) and a terminated
//! option is replaced by the master's choice. Deterministic files choose by argmax and terminate where
//! beta >= 0.5, as `DAC.predict(deterministic=True)`; sampling files draw both from the engine's seeded
//! per-episode policy stream. The action is the chosen option's mean action.

use std::path::Path;

use rand::Rng as _;
use sha2::{Digest, Sha256};

use super::format::{
    CHECKSUM_BYTES, MAX_OPTIONS, OPTIONS_FORMAT_VERSION as FORMAT_VERSION, Reader, read_file,
};
use super::network::Actor;
use crate::error::{ActorFormatError as F, SimError};
use crate::rng::Rng;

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

// The actor file's byte reader, with the one read an options file adds.
impl Reader<'_> {
    /// One embedded network file, checked to map `n_in` values to `n_out`.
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
        OptionsActor::parse(&read_file(path)?).map_err(|source| SimError::Actor {
            path: path.display().to_string(),
            source,
        })
    }

    /// Parses an options file's bytes; the error says what is wrong and where.
    pub fn parse(bytes: &[u8]) -> Result<OptionsActor, F> {
        let (r, version) =
            Reader::after_magic(bytes, "export a DAC checkpoint with piste.dac.export_dac")?;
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
        let metadata = r.metadata()?;
        let obs_dim = r.u32("the observation size")? as usize;
        let act_dim = r.u32("the action size")? as usize;
        let k = r.u32("the option count")? as usize;
        if k == 0 || k > MAX_OPTIONS {
            return Err(F::OptionCount {
                found: k,
                max: MAX_OPTIONS,
            });
        }
        let choice = match r.u8("the option choice")? {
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

#[cfg(test)]
#[path = "options_tests.rs"]
mod tests;
