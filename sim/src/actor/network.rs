//! One network of an actor file (format versions 1, 2 and 4): its layers as the file lists them,
//! how its output becomes an action, its action distribution, and the evaluator its version is
//! played with (`eval`: float64 for version 1, float32 otherwise).

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use sha2::{Digest, Sha256};

use super::distribution::{self, Distribution};
use super::eval::Net;
use super::format::{
    CHECKSUM_BYTES, MAX_FILE_BYTES, MAX_OPS, MAX_PARAMETERS, READ_VERSIONS, Reader, read_file,
};
use crate::error::{ActorFormatError, ActorFormatError as F, SimError};

/// One step of the network, in file order.
#[derive(Debug, Clone)]
pub enum Op {
    /// `y = W x + b`, W of shape (out, in). W stays float32 in memory (its exact stored values, which
    /// widen to float64 without rounding): half the memory traffic, which bounds a wide layer's cost.
    Dense {
        weights: DMatrix<f32>,
        bias: DVector<f64>,
    },
    Tanh,
    Relu,
    /// `x` if positive, else `slope * x` (torch's LeakyReLU).
    LeakyRelu {
        slope: f64,
    },
    /// `x` if positive, else `alpha * (exp(x) - 1)` (torch's ELU).
    Elu {
        alpha: f64,
    },
    Sigmoid,
    /// `x * sigmoid(x)` (torch's SiLU).
    Silu,
    /// Clamp each value to [min, max] (torch's Hardtanh, SAC's `clip_mean` under gSDE).
    Clamp {
        min: f64,
        max: f64,
    },
}

/// How the network's output becomes an action, as SB3's `predict` does it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    /// Clip to [low, high] (policies without `squash_output`: PPO, A2C).
    Clip,
    /// Map [-1, 1] to [low, high]: `low + 0.5 (a + 1) (high - low)` (squashed policies: SAC, TD3).
    Unscale,
}

/// A parsed actor file.
#[derive(Debug, Clone)]
pub struct Actor {
    /// The file's format version: 1 is evaluated in float64, 2 and 4 in float32 (see the module docs).
    pub version: u32,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub ops: Vec<Op>,
    pub output: Output,
    pub low: Vec<f64>,
    pub high: Vec<f64>,
    /// The provenance block (algorithm, source checkpoint's sha256, versions), a JSON object.
    pub metadata: serde_json::Map<String, serde_json::Value>,
    /// What a sampled player draws from (version 4; `Distribution::None` before).
    pub distribution: Distribution,
    net: Evaluator,
}

/// The network laid out for the float type its version is played in.
#[derive(Debug, Clone)]
enum Evaluator {
    F64(Net<f64>),
    F32(Net<f32>),
}

impl Actor {
    /// Reads and checks an actor file: every problem is an `SimError::Actor` naming the file.
    pub fn load(path: &Path) -> Result<Actor, SimError> {
        Actor::parse(&read_file(path)?).map_err(|source| SimError::Actor {
            path: path.display().to_string(),
            source,
        })
    }

    /// Parses an actor file's bytes; the error says what is wrong and where.
    pub fn parse(bytes: &[u8]) -> Result<Actor, ActorFormatError> {
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(F::TooLarge {
                len: bytes.len() as u64,
                max: MAX_FILE_BYTES,
            });
        }
        let (mut r, version) =
            Reader::after_magic(bytes, "export an SB3 checkpoint with piste.export_actor")?;
        if !READ_VERSIONS.contains(&version) {
            return Err(F::Version { version });
        }
        let metadata = r.metadata()?;
        let obs_dim = r.dim("the observation size")?;
        let act_dim = r.dim("the action size")?;
        let ops = ops(&mut r, obs_dim, act_dim)?;
        let output = match r.u8("the output mode")? {
            1 => Output::Clip,
            2 => Output::Unscale,
            found => return Err(F::UnknownOutputMode { found }),
        };
        let low = r.f32s(act_dim, "the action lower bounds")?;
        let high = r.f32s(act_dim, "the action upper bounds")?;
        for (j, (l, h)) in low.iter().zip(&high).enumerate() {
            if l > h {
                return Err(F::EmptyBounds {
                    action: j,
                    low: *l,
                    high: *h,
                });
            }
        }
        let distribution = if version >= 4 {
            distribution::parse(&mut r, &ops, obs_dim, act_dim, output)?
        } else {
            Distribution::None
        };
        let body_end = r.at;
        let stored = r.take(CHECKSUM_BYTES, "the checksum")?;
        if r.at != bytes.len() {
            return Err(F::TrailingBytes {
                count: bytes.len() - r.at,
                place: "after",
            });
        }
        let computed = Sha256::digest(&bytes[..body_end]);
        if computed.as_slice() != stored {
            return Err(F::Checksum);
        }
        let net = if version >= 2 {
            Evaluator::F32(Net::of_ops(&ops, obs_dim, output, &low, &high))
        } else {
            Evaluator::F64(Net::of_ops(&ops, obs_dim, output, &low, &high))
        };
        Ok(Actor {
            version,
            obs_dim,
            act_dim,
            ops,
            output,
            low,
            high,
            metadata,
            distribution,
            net,
        })
    }

    /// The provenance block as JSON text.
    pub fn metadata_json(&self) -> String {
        serde_json::Value::Object(self.metadata.clone()).to_string()
    }

    /// The actions for `rows` observations at once (row-major), into `out` (row-major, `act_dim` per
    /// row): row k comes out exactly as `forward` gives it for observation k alone.
    pub fn forward_rows(&self, obs: &[f32], rows: usize, out: &mut [f64]) {
        match &self.net {
            Evaluator::F64(net) => net.forward(obs, rows, out),
            Evaluator::F32(net) => net.forward(obs, rows, out),
        }
    }

    /// The action for one observation: `out` receives `act_dim` values. No randomness is involved.
    pub fn forward(&self, obs: &[f32], out: &mut [f64]) {
        debug_assert_eq!(obs.len(), self.obs_dim);
        debug_assert_eq!(out.len(), self.act_dim);
        self.forward_rows(obs, 1, out)
    }
}

/// The layer list: its count, then each layer's kind byte and parameters, checked to chain from
/// `obs_dim` values to `act_dim`.
fn ops(r: &mut Reader<'_>, obs_dim: usize, act_dim: usize) -> Result<Vec<Op>, ActorFormatError> {
    let n_ops = r.u32("the layer count")? as usize;
    if n_ops > MAX_OPS {
        return Err(F::TooManyLayers {
            found: n_ops,
            max: MAX_OPS,
        });
    }
    let mut ops = Vec::with_capacity(n_ops);
    let (mut width, mut parameters) = (obs_dim, 0usize);
    for k in 0..n_ops {
        let at = r.at;
        let tag = r.u8(&format!("layer {k}'s kind"))?;
        let op = match tag {
            1 => {
                let n_in = r.dim(&format!("layer {k}'s input size"))?;
                let n_out = r.dim(&format!("layer {k}'s output size"))?;
                if n_in != width {
                    return Err(F::LayerInputs {
                        layer: k,
                        at,
                        expected: width,
                        found: n_in,
                    });
                }
                parameters += n_in * n_out + n_out;
                if parameters > MAX_PARAMETERS {
                    return Err(F::TooManyParameters {
                        max: MAX_PARAMETERS,
                    });
                }
                let w = r.f32s_exact(n_in * n_out, &format!("layer {k}'s weights"))?;
                let b = r.f32s(n_out, &format!("layer {k}'s biases"))?;
                width = n_out;
                // The file is row-major (out, in), as torch stores `Linear.weight`.
                Op::Dense {
                    weights: DMatrix::from_row_slice(n_out, n_in, &w),
                    bias: DVector::from_vec(b),
                }
            }
            2 => Op::Tanh,
            3 => Op::Relu,
            4 => Op::LeakyRelu {
                slope: r.f32(&format!("layer {k}'s slope"))?,
            },
            5 => Op::Elu {
                alpha: r.f32(&format!("layer {k}'s alpha"))?,
            },
            6 => Op::Sigmoid,
            7 => Op::Silu,
            8 => {
                let min = r.f32(&format!("layer {k}'s minimum"))?;
                let max = r.f32(&format!("layer {k}'s maximum"))?;
                if min > max {
                    return Err(F::EmptyClamp { layer: k, min, max });
                }
                Op::Clamp { min, max }
            }
            found => {
                return Err(F::UnknownLayer {
                    layer: k,
                    at,
                    found,
                });
            }
        };
        ops.push(op);
    }
    if width != act_dim {
        return Err(F::OutputSize {
            expected: act_dim,
            found: width,
        });
    }
    Ok(ops)
}

#[cfg(test)]
#[path = "network_tests.rs"]
mod tests;
