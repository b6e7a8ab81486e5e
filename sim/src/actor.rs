//! Checkpoint opponents: the deterministic actor network of a stable-baselines3 checkpoint, exported
//! once into a piste actor file (`piste.export_actor`) and evaluated here, in Rust, so
//! self-play costs no Python per step. The file format is documented in docs/checkpoints.md; this
//! module is its reader and must stay in step with `bindings/python/piste/players/actor.py`, its writer.
//!
//! Weights are stored as float32 (exactly torch's parameters). Files of format version 2 and 4 are
//! evaluated in float32, all envs of a share at once, one matrix product per layer (`actor32`); files
//! of version 1 keep the float64 evaluation they were recorded with, env by env, so a match against
//! one plays the same controls as before. Either way the engine's actions equal SB3's float32
//! `predict(deterministic=True)` within 1e-5. Version 4 (what the exporter writes) is version 2 plus
//! the policy's action distribution, which a sampled player draws from (`distribution`); version 3
//! is the options (DAC) file of `options_actor`.

use std::cell::RefCell;
use std::io::Read as _;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use sha2::{Digest, Sha256};

use crate::actor32::Net32;
use crate::distribution::{Distribution, NoDistribution, Sampler};
use crate::error::{ActorFormatError, ActorFormatError as F, SimError};
use crate::layout::NJ;
use crate::observation::OBS_SIZE;
use crate::opponent::Policy;
use crate::rng::Rng;

/// The first 8 bytes of every actor file.
pub const MAGIC: &[u8; 8] = b"PISTEACT";
/// The format version the exporter writes; this reader also reads versions 1 and 2 (see the module docs).
pub const FORMAT_VERSION: u32 = 4;
/// The versions this reader reads.
pub const READ_VERSIONS: [u32; 3] = [1, 2, 4];
/// The file name suffix the exporter writes (any file starting with `MAGIC` loads as well).
pub const SUFFIX: &str = ".piste-actor";

/// Caps on what a file may declare, checked before anything is allocated.
pub const MAX_FILE_BYTES: u64 = 256 << 20;
pub const MAX_METADATA_BYTES: usize = 64 << 10;
pub const MAX_WIDTH: usize = 8192;
pub const MAX_OPS: usize = 64;
pub const MAX_PARAMETERS: usize = 32 << 20;

const CHECKSUM_BYTES: usize = 32;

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
    /// The file's format version: 1 is evaluated in float64, 2 in float32 (see the module docs).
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
    max_width: usize,
    /// The float32 layout of a version-2 network.
    net32: Option<Net32>,
}

thread_local! {
    // Two ping-pong buffers per thread, so a step allocates nothing once they have grown.
    static SCRATCH: RefCell<(Vec<f64>, Vec<f64>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

impl Actor {
    /// Reads and checks an actor file: every problem is an `SimError::Actor` naming the file.
    pub fn load(path: &Path) -> Result<Actor, SimError> {
        let err = |source: F| SimError::Actor {
            path: path.display().to_string(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(|e| SimError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        if !meta.is_file() {
            return Err(err(F::NotAFile));
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(err(F::TooLarge {
                len: meta.len(),
                max: MAX_FILE_BYTES,
            }));
        }
        let mut bytes = Vec::with_capacity(meta.len() as usize);
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
            .map_err(|e| SimError::Io {
                path: path.display().to_string(),
                source: e,
            })?;
        Actor::parse(&bytes).map_err(err)
    }

    /// Parses an actor file's bytes; the error says what is wrong and where.
    pub fn parse(bytes: &[u8]) -> Result<Actor, ActorFormatError> {
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(F::TooLarge {
                len: bytes.len() as u64,
                max: MAX_FILE_BYTES,
            });
        }
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(F::NotAnActor {
                hint: "export an SB3 checkpoint with piste.export_actor",
            });
        }
        let mut r = Reader {
            bytes,
            at: MAGIC.len(),
        };
        let version = r.u32("the format version")?;
        if !READ_VERSIONS.contains(&version) {
            return Err(F::Version { version });
        }
        let meta_len = r.u32("the metadata length")? as usize;
        if meta_len > MAX_METADATA_BYTES {
            return Err(F::MetadataTooLarge {
                len: meta_len,
                max: MAX_METADATA_BYTES,
            });
        }
        let meta_bytes = r.take(meta_len, "the metadata")?;
        let metadata = match serde_json::from_slice::<serde_json::Value>(meta_bytes) {
            Ok(serde_json::Value::Object(m)) => m,
            Ok(_) => return Err(F::MetadataNotObject),
            Err(e) => return Err(F::MetadataJson(e)),
        };
        let obs_dim = r.dim("the observation size")?;
        let act_dim = r.dim("the action size")?;
        let n_ops = r.u32("the layer count")? as usize;
        if n_ops > MAX_OPS {
            return Err(F::TooManyLayers {
                found: n_ops,
                max: MAX_OPS,
            });
        }
        let mut ops = Vec::with_capacity(n_ops);
        let (mut width, mut max_width, mut parameters) = (obs_dim, obs_dim, 0usize);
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
                    max_width = max_width.max(n_out);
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
            crate::distribution::parse(&mut r, &ops, obs_dim, act_dim, output)?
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
        let mut a = Actor {
            version,
            obs_dim,
            act_dim,
            ops,
            output,
            low,
            high,
            metadata,
            distribution,
            max_width,
            net32: None,
        };
        if version >= 2 {
            a.net32 = Some(Net32::new(&a));
        }
        Ok(a)
    }

    /// The provenance block as JSON text.
    pub fn metadata_json(&self) -> String {
        serde_json::Value::Object(self.metadata.clone()).to_string()
    }

    /// The actions for `rows` observations at once (row-major), into `out` (row-major, `act_dim` per
    /// row): row k comes out exactly as `forward` gives it for observation k alone.
    pub fn forward_rows(&self, obs: &[f32], rows: usize, out: &mut [f64]) {
        match &self.net32 {
            Some(net) => net.forward(obs, rows, out),
            None => {
                for (o, a) in obs
                    .chunks_exact(self.obs_dim)
                    .zip(out.chunks_exact_mut(self.act_dim))
                {
                    self.forward64(o, a);
                }
            }
        }
    }

    /// The action for one observation: `out` receives `act_dim` values. No randomness is involved.
    pub fn forward(&self, obs: &[f32], out: &mut [f64]) {
        match &self.net32 {
            Some(net) => net.forward(obs, 1, out),
            None => self.forward64(obs, out),
        }
    }

    /// Version 1's evaluation: one observation in float64.
    fn forward64(&self, obs: &[f32], out: &mut [f64]) {
        debug_assert_eq!(obs.len(), self.obs_dim);
        debug_assert_eq!(out.len(), self.act_dim);
        SCRATCH.with(|s| {
            let (a, b) = &mut *s.borrow_mut();
            if a.len() < self.max_width {
                a.resize(self.max_width, 0.0);
                b.resize(self.max_width, 0.0);
            }
            let (mut cur, mut next) = (a, b);
            for (c, o) in cur.iter_mut().zip(obs) {
                *c = f64::from(*o);
            }
            let mut width = self.obs_dim;
            for op in &self.ops {
                match op {
                    Op::Dense { weights, bias } => {
                        let n_out = bias.len();
                        let y = &mut next[..n_out];
                        y.copy_from_slice(bias.as_slice());
                        dense(weights.as_slice(), &cur[..width], y);
                        std::mem::swap(&mut cur, &mut next);
                        width = n_out;
                    }
                    Op::Tanh => cur[..width].iter_mut().for_each(|v| *v = v.tanh()),
                    Op::Relu => cur[..width].iter_mut().for_each(|v| *v = v.max(0.0)),
                    Op::LeakyRelu { slope } => cur[..width].iter_mut().for_each(|v| {
                        if *v < 0.0 {
                            *v *= slope
                        }
                    }),
                    Op::Elu { alpha } => cur[..width].iter_mut().for_each(|v| {
                        if *v <= 0.0 {
                            *v = alpha * v.exp_m1()
                        }
                    }),
                    Op::Sigmoid => cur[..width].iter_mut().for_each(|v| *v = sigmoid(*v)),
                    Op::Silu => cur[..width].iter_mut().for_each(|v| *v *= sigmoid(*v)),
                    Op::Clamp { min, max } => cur[..width]
                        .iter_mut()
                        .for_each(|v| *v = v.clamp(*min, *max)),
                }
            }
            for (j, o) in out.iter_mut().enumerate() {
                let (l, h, v) = (self.low[j], self.high[j], cur[j]);
                *o = match self.output {
                    Output::Clip => v.clamp(l, h),
                    Output::Unscale => l + 0.5 * (v + 1.0) * (h - l),
                };
            }
        })
    }
}

/// `y += W x` for a column-major (out, in) W: column by column, y += W[:, j] x_j, in float64.
///
/// Each y_i is summed in the same order (j = 0, 1, ...) with a separate multiply and add (Rust never
/// fuses them into an FMA), so the wide AVX2 path gives the same bits as the baseline one: a replay
/// against a checkpoint does not depend on the machine's vector width.
fn dense(w: &[f32], x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { dense_avx2(w, x, y) };
        }
    }
    dense_portable(w, x, y)
}

#[inline(always)]
fn dense_portable(w: &[f32], x: &[f64], y: &mut [f64]) {
    let n = y.len();
    // Four columns per pass keep y_i in a register between them; the order of its sums is unchanged.
    let (blocks, rest) = x.split_at(x.len() - x.len() % 4);
    for (k, xs) in blocks.chunks_exact(4).enumerate() {
        let c = &w[4 * k * n..4 * (k + 1) * n];
        let (c0, c1, c2, c3) = (&c[..n], &c[n..2 * n], &c[2 * n..3 * n], &c[3 * n..]);
        for i in 0..n {
            let mut t = y[i];
            t += f64::from(c0[i]) * xs[0];
            t += f64::from(c1[i]) * xs[1];
            t += f64::from(c2[i]) * xs[2];
            t += f64::from(c3[i]) * xs[3];
            y[i] = t;
        }
    }
    for (col, xj) in w[blocks.len() * n..].chunks_exact(n).zip(rest) {
        for (yi, wi) in y.iter_mut().zip(col) {
            *yi += f64::from(*wi) * xj;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_avx2(w: &[f32], x: &[f64], y: &mut [f64]) {
    dense_portable(w, x, y)
}

fn sigmoid(v: f64) -> f64 {
    1.0 / (1.0 + (-v).exp())
}

/// Bounds-checked little-endian reads; every error names what was being read and where.
pub(crate) struct Reader<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ActorFormatError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| F::Truncated {
                field: what.to_string(),
                len: self.bytes.len(),
                n,
                at: self.at,
            })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, ActorFormatError> {
        Ok(self.take(1, what)?[0])
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, ActorFormatError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A layer or vector size: 1 to MAX_WIDTH.
    pub(crate) fn dim(&mut self, what: &str) -> Result<usize, ActorFormatError> {
        let at = self.at;
        let n = self.u32(what)? as usize;
        if n == 0 || n > MAX_WIDTH {
            return Err(F::OutOfRange {
                field: what.to_string(),
                found: n,
                at,
                max: MAX_WIDTH,
            });
        }
        Ok(n)
    }
    pub(crate) fn f32(&mut self, what: &str) -> Result<f64, ActorFormatError> {
        let at = self.at;
        let b = self.take(4, what)?;
        let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if !v.is_finite() {
            return Err(F::NotFinite {
                field: what.to_string(),
                found: v,
                at,
            });
        }
        Ok(f64::from(v))
    }
    pub(crate) fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f64>, ActorFormatError> {
        Ok(self
            .f32s_exact(n, what)?
            .into_iter()
            .map(f64::from)
            .collect())
    }
    pub(crate) fn f32s_exact(
        &mut self,
        n: usize,
        what: &str,
    ) -> Result<Vec<f32>, ActorFormatError> {
        let at = self.at;
        let bytes = self.take(n * 4, what)?;
        let mut v = Vec::with_capacity(n);
        for (i, c) in bytes.chunks_exact(4).enumerate() {
            let x = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            if !x.is_finite() {
                return Err(F::NotFiniteValue {
                    field: what.to_string(),
                    index: i,
                    found: x,
                    at: at + 4 * i,
                });
            }
            v.push(x);
        }
        Ok(v)
    }
}

/// Whether `path` is a regular file that starts with the actor magic tag (reads 8 bytes at most).
pub fn has_magic(path: &Path) -> bool {
    if !path.is_file() {
        return false;
    }
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == MAGIC
}

/// The name a network loaded from `path` plays under, once it is checked to fit a fencer: 60
/// observations in, 10 controls out.
pub(crate) fn fencer_policy_name(
    path: &Path,
    obs_dim: usize,
    act_dim: usize,
) -> Result<String, SimError> {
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
            Some(s) => s.sample_rows(obs, 1, out, |_, eps| {
                crate::distribution::standard_normals(rng, eps)
            }),
            None => self.actor.forward(obs, out),
        }
    }
    fn act_batch(
        &self,
        obs: &[[f32; OBS_SIZE]],
        states: &mut [crate::opponent::PolicyState],
        out: &mut [[f64; NJ]],
    ) {
        match &self.sampler {
            // Each env draws from its own stream, so its controls do not depend on the batch.
            Some(s) => s.sample_rows(
                obs.as_flattened(),
                obs.len(),
                out.as_flattened_mut(),
                |k, eps| crate::distribution::standard_normals(&mut states[k].rng, eps),
            ),
            None => self
                .actor
                .forward_rows(obs.as_flattened(), obs.len(), out.as_flattened_mut()),
        }
    }
}

#[cfg(test)]
#[path = "actor_tests.rs"]
mod tests;
