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
use crate::distribution::{Distribution, Sampler};
use crate::error::SimError;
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
        let err = |message: String| SimError::Actor {
            path: path.display().to_string(),
            message,
        };
        let meta = std::fs::metadata(path).map_err(|e| SimError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        if !meta.is_file() {
            return Err(err("not a regular file".into()));
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(err(format!(
                "{} bytes is more than an actor file may hold ({MAX_FILE_BYTES})",
                meta.len()
            )));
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

    /// Parses an actor file's bytes; the error is a sentence about what is wrong and where.
    pub fn parse(bytes: &[u8]) -> Result<Actor, String> {
        if bytes.len() as u64 > MAX_FILE_BYTES {
            return Err(format!(
                "{} bytes is more than an actor file may hold ({MAX_FILE_BYTES})",
                bytes.len()
            ));
        }
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(format!(
                "not a piste actor file (it does not start with {:?}); export an SB3 checkpoint with piste.export_actor",
                std::str::from_utf8(MAGIC).unwrap_or("PISTEACT")
            ));
        }
        let mut r = Reader {
            bytes,
            at: MAGIC.len(),
        };
        let version = r.u32("the format version")?;
        if !READ_VERSIONS.contains(&version) {
            return Err(format!(
                "format version {version}; this piste reads versions 1, 2 and 4 (re-export the checkpoint)"
            ));
        }
        let meta_len = r.u32("the metadata length")? as usize;
        if meta_len > MAX_METADATA_BYTES {
            return Err(format!(
                "metadata of {meta_len} bytes; at most {MAX_METADATA_BYTES} are allowed"
            ));
        }
        let meta_bytes = r.take(meta_len, "the metadata")?;
        let metadata = match serde_json::from_slice::<serde_json::Value>(meta_bytes) {
            Ok(serde_json::Value::Object(m)) => m,
            Ok(_) => return Err("the metadata is not a JSON object".into()),
            Err(e) => return Err(format!("the metadata is not valid JSON: {e}")),
        };
        let obs_dim = r.dim("the observation size")?;
        let act_dim = r.dim("the action size")?;
        let n_ops = r.u32("the layer count")? as usize;
        if n_ops > MAX_OPS {
            return Err(format!("{n_ops} layers; at most {MAX_OPS} are allowed"));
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
                        return Err(format!(
                            "layer {k} (dense, at byte {at}) takes {n_in} inputs but receives {width}"
                        ));
                    }
                    parameters += n_in * n_out + n_out;
                    if parameters > MAX_PARAMETERS {
                        return Err(format!("more than {MAX_PARAMETERS} parameters"));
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
                        return Err(format!(
                            "layer {k} clamps to [{min}, {max}], an empty range"
                        ));
                    }
                    Op::Clamp { min, max }
                }
                other => return Err(format!("layer {k} (at byte {at}) has unknown kind {other}")),
            };
            ops.push(op);
        }
        if width != act_dim {
            return Err(format!(
                "the network outputs {width} values but the action size is {act_dim}"
            ));
        }
        let output = match r.u8("the output mode")? {
            1 => Output::Clip,
            2 => Output::Unscale,
            other => {
                return Err(format!(
                    "unknown output mode {other} (1 = clip, 2 = unscale)"
                ));
            }
        };
        let low = r.f32s(act_dim, "the action lower bounds")?;
        let high = r.f32s(act_dim, "the action upper bounds")?;
        for (j, (l, h)) in low.iter().zip(&high).enumerate() {
            if l > h {
                return Err(format!("action {j}'s bounds [{l}, {h}] are empty"));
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
            return Err(format!(
                "{} unexpected bytes after the checksum",
                bytes.len() - r.at
            ));
        }
        let computed = Sha256::digest(&bytes[..body_end]);
        if computed.as_slice() != stored {
            return Err("checksum mismatch: the file was altered or damaged after it was written (re-export it)".into());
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
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            format!(
                "truncated: the file ends at byte {} while reading {what} ({n} bytes from byte {})",
                self.bytes.len(),
                self.at
            )
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, String> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A layer or vector size: 1 to MAX_WIDTH.
    pub(crate) fn dim(&mut self, what: &str) -> Result<usize, String> {
        let at = self.at;
        let n = self.u32(what)? as usize;
        if n == 0 || n > MAX_WIDTH {
            return Err(format!(
                "{what} is {n} (at byte {at}); it must be 1 to {MAX_WIDTH}"
            ));
        }
        Ok(n)
    }
    pub(crate) fn f32(&mut self, what: &str) -> Result<f64, String> {
        let at = self.at;
        let b = self.take(4, what)?;
        let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if !v.is_finite() {
            return Err(format!(
                "{what} is {v} (at byte {at}); values must be finite"
            ));
        }
        Ok(f64::from(v))
    }
    pub(crate) fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f64>, String> {
        Ok(self
            .f32s_exact(n, what)?
            .into_iter()
            .map(f64::from)
            .collect())
    }
    pub(crate) fn f32s_exact(&mut self, n: usize, what: &str) -> Result<Vec<f32>, String> {
        let at = self.at;
        let bytes = self.take(n * 4, what)?;
        let mut v = Vec::with_capacity(n);
        for (i, c) in bytes.chunks_exact(4).enumerate() {
            let x = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            if !x.is_finite() {
                return Err(format!(
                    "{what}: value {i} is {x} (at byte {}); values must be finite",
                    at + 4 * i
                ));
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
            message: format!(
                "the network maps {obs_dim} observations to {act_dim} actions; a fencer has {OBS_SIZE} observations and {NJ} controls"
            ),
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
    /// A file without one plays deterministically; the `String` says why (None: it samples).
    pub fn load_sampled(path: &Path) -> Result<(ActorPolicy, Option<String>), SimError> {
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
mod tests {
    use super::*;

    /// Writes an actor file the way the Python exporter does (kept in step with checkpoint.py).
    struct Builder {
        obs: u32,
        act: u32,
        ops: Vec<u8>,
        n_ops: u32,
        output: u8,
        low: Vec<f32>,
        high: Vec<f32>,
        metadata: Vec<u8>,
        /// 2 writes version 2's layout; 4 appends `dist` (the distribution section).
        version: u32,
        dist: Vec<u8>,
    }

    impl Builder {
        fn new(obs: u32, act: u32) -> Builder {
            Builder {
                obs,
                act,
                ops: Vec::new(),
                n_ops: 0,
                output: 1,
                low: vec![-2.0; act as usize],
                high: vec![2.0; act as usize],
                metadata: br#"{"algorithm":"test"}"#.to_vec(),
                version: 2,
                dist: vec![0],
            }
        }
        fn dense(
            mut self,
            n_in: u32,
            n_out: u32,
            f: impl Fn(usize, usize) -> f32,
            b: impl Fn(usize) -> f32,
        ) -> Builder {
            self.ops.push(1);
            self.ops.extend(n_in.to_le_bytes());
            self.ops.extend(n_out.to_le_bytes());
            for o in 0..n_out as usize {
                for i in 0..n_in as usize {
                    self.ops.extend(f(o, i).to_le_bytes());
                }
            }
            for o in 0..n_out as usize {
                self.ops.extend(b(o).to_le_bytes());
            }
            self.n_ops += 1;
            self
        }
        fn op(mut self, tag: u8, params: &[f32]) -> Builder {
            self.ops.push(tag);
            for p in params {
                self.ops.extend(p.to_le_bytes());
            }
            self.n_ops += 1;
            self
        }
        fn body(&self) -> Vec<u8> {
            let mut v = MAGIC.to_vec();
            v.extend(self.version.to_le_bytes());
            v.extend((self.metadata.len() as u32).to_le_bytes());
            v.extend(&self.metadata);
            v.extend(self.obs.to_le_bytes());
            v.extend(self.act.to_le_bytes());
            v.extend(self.n_ops.to_le_bytes());
            v.extend(&self.ops);
            v.push(self.output);
            for x in self.low.iter().chain(&self.high) {
                v.extend(x.to_le_bytes());
            }
            if self.version >= 4 {
                v.extend(&self.dist);
            }
            v
        }
        fn bytes(&self) -> Vec<u8> {
            seal(self.body())
        }
    }

    fn seal(mut body: Vec<u8>) -> Vec<u8> {
        let d = Sha256::digest(&body);
        body.extend(d);
        body
    }

    fn fencer() -> Builder {
        Builder::new(60, 10)
            .dense(
                60,
                8,
                |o, i| ((o * 7 + i * 3) % 11) as f32 * 0.05 - 0.25,
                |o| o as f32 * 0.1,
            )
            .op(2, &[])
            .dense(8, 10, |o, i| if o == i % 10 { 1.5 } else { -0.2 }, |_| 0.0)
    }

    fn err(bytes: &[u8]) -> String {
        Actor::parse(bytes).expect_err("should be refused")
    }

    #[test]
    fn a_small_network_matches_a_hand_computation() {
        let b = Builder::new(2, 2)
            .dense(
                2,
                3,
                |o, i| [[1.0, -1.0], [0.5, 0.5], [2.0, 0.0]][o][i],
                |o| [0.0, 0.1, -1.0][o],
            )
            .op(3, &[]) // relu
            .dense(
                3,
                2,
                |o, i| [[1.0, 0.0, 1.0], [0.0, -1.0, 0.5]][o][i],
                |_| 0.25,
            );
        let a = Actor::parse(&b.bytes()).unwrap();
        let x = [0.5f32, 1.0];
        let h = [
            (0.5f64 - 1.0).max(0.0),
            (0.25 + 0.5 + 0.1f64).max(0.0),
            (1.0f64 - 1.0).max(0.0),
        ];
        let expected = [
            (h[0] + h[2] + 0.25).clamp(-2.0, 2.0),
            (-h[1] + 0.5 * h[2] + 0.25).clamp(-2.0, 2.0),
        ];
        let mut out = [0.0; 2];
        a.forward(&x, &mut out);
        for j in 0..2 {
            assert!(
                (out[j] - expected[j]).abs() < 1e-6,
                "{out:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn clip_and_unscale_follow_sb3() {
        let mut b = Builder::new(1, 2).dense(1, 2, |o, _| [10.0, -0.5][o], |_| 0.0);
        b.low = vec![-1.0, 0.0];
        b.high = vec![3.0, 4.0];
        let clip = Actor::parse(&b.bytes()).unwrap();
        let mut out = [0.0; 2];
        clip.forward(&[1.0], &mut out);
        assert_eq!(out, [3.0, 0.0]);
        b.output = 2;
        let unscale = Actor::parse(&b.bytes()).unwrap();
        unscale.forward(&[1.0], &mut out);
        // low + 0.5 (a + 1) (high - low)
        assert_eq!(out, [-1.0 + 0.5 * 11.0 * 4.0, 0.0 + 0.5 * 0.5 * 4.0]);
    }

    #[test]
    fn activations_follow_torch() {
        for (tag, params, x, y) in [
            (4u8, vec![0.1f32], -2.0f32, -0.2f64),
            (5, vec![1.0], -1.0, (-1.0f64).exp_m1()),
            (6, vec![], 0.0, 0.5),
            (7, vec![], 1.0, 1.0 / (1.0 + (-1.0f64).exp())),
            (8, vec![-0.5, 0.5], -3.0, -0.5),
            (2, vec![], 0.5, 0.5f64.tanh()),
        ] {
            let b = Builder::new(1, 1).op(tag, &params);
            let a = Actor::parse(&b.bytes()).unwrap();
            let mut out = [0.0];
            a.forward(&[x], &mut out);
            assert!((out[0] - y).abs() < 1e-6, "tag {tag}: {} vs {y}", out[0]);
        }
    }

    #[test]
    fn a_fencer_policy_loads_from_a_file_and_is_named_by_its_stem() {
        let dir = std::env::temp_dir().join(format!("piste-actor-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sparring.piste-actor");
        std::fs::write(&path, fencer().bytes()).unwrap();
        let p = crate::opponent::resolve(path.to_str().unwrap()).unwrap();
        assert_eq!(p.name(), "sparring");
        let obs = [0.3f32; OBS_SIZE];
        let (mut a, mut b) = ([0.0; NJ], [0.0; NJ]);
        let mut rng = crate::rng::episode_rng(0, 0, 0, crate::rng::Stream::RightPolicy);
        p.act(&obs, &mut rng, &mut a);
        p.act(&obs, &mut rng, &mut b);
        assert_eq!(a, b, "deterministic");
        assert!(a.iter().all(|v| (-2.0..=2.0).contains(v)));
        // A file without the suffix loads by its magic tag.
        let plain = dir.join("plain");
        std::fs::write(&plain, fencer().bytes()).unwrap();
        assert_eq!(
            crate::opponent::resolve(plain.to_str().unwrap())
                .unwrap()
                .name(),
            "plain"
        );
        // The wrong sizes for a fencer are refused.
        let small = dir.join("small.piste-actor");
        std::fs::write(
            &small,
            Builder::new(2, 2).dense(2, 2, |_, _| 1.0, |_| 0.0).bytes(),
        )
        .unwrap();
        let e = crate::opponent::resolve(small.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("2 observations") && e.contains("small.piste-actor"),
            "{e}"
        );
        // An SB3 checkpoint must be exported first.
        let zip = dir.join("model.zip");
        std::fs::write(&zip, b"PK\x03\x04").unwrap();
        let e = crate::opponent::resolve(zip.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("export"), "{e}");
        let e = crate::opponent::resolve(dir.join("missing.piste-actor").to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.piste-actor"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_vector_paths_give_the_same_bits_as_a_plain_loop() {
        use rand::Rng as _;
        let mut rng = crate::rng::episode_rng(3, 0, 0, crate::rng::Stream::StartNoise);
        for (n_in, n_out) in [(60, 256), (7, 3), (1, 1), (13, 10), (256, 10)] {
            let w: Vec<f32> = (0..n_in * n_out)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect();
            let x: Vec<f64> = (0..n_in).map(|_| rng.random_range(-3.0..3.0)).collect();
            let b: Vec<f64> = (0..n_out).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut plain = b.clone();
            for (j, xj) in x.iter().enumerate() {
                for (i, yi) in plain.iter_mut().enumerate() {
                    *yi += f64::from(w[j * n_out + i]) * xj;
                }
            }
            let (mut fast, mut portable) = (b.clone(), b.clone());
            dense(&w, &x, &mut fast);
            dense_portable(&w, &x, &mut portable);
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&plain), "{n_in}x{n_out}");
            assert_eq!(bits(&portable), bits(&plain), "{n_in}x{n_out}");
        }
    }

    fn version(mut bytes: Vec<u8>, v: u32) -> Vec<u8> {
        bytes.truncate(bytes.len() - CHECKSUM_BYTES);
        bytes[8..12].copy_from_slice(&v.to_le_bytes());
        seal(bytes)
    }

    #[test]
    fn version_2_runs_in_float32_in_batches_and_version_1_in_float64() {
        use rand::Rng as _;
        let wide = Builder::new(60, 10)
            .dense(
                60,
                64,
                |o, i| (((o * 31 + i * 17) % 23) as f32 - 11.0) * 0.03,
                |o| o as f32 * 0.01,
            )
            .op(2, &[])
            .dense(
                64,
                64,
                |o, i| (((o * 13 + i * 7) % 19) as f32 - 9.0) * 0.04,
                |_| 0.05,
            )
            .op(2, &[])
            .dense(
                64,
                10,
                |o, i| (((o * 5 + i * 3) % 7) as f32 - 3.0) * 0.3,
                |_| 0.0,
            );
        let v2 = Actor::parse(&wide.bytes()).unwrap();
        let v1 = Actor::parse(&version(wide.bytes(), 1)).unwrap();
        assert_eq!((v1.version, v2.version), (1, 2));
        let mut rng = crate::rng::episode_rng(9, 0, 0, crate::rng::Stream::StartNoise);
        let rows = 19;
        let obs: Vec<f32> = (0..rows * 60)
            .map(|_| rng.random_range(-2.0f32..2.0))
            .collect();
        let (mut a1, mut a2) = (vec![0.0; rows * 10], vec![0.0; rows * 10]);
        v1.forward_rows(&obs, rows, &mut a1);
        v2.forward_rows(&obs, rows, &mut a2);
        let worst = a1
            .iter()
            .zip(&a2)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-5 && worst > 0.0,
            "float32 against float64: {worst}"
        );
        for k in 0..rows {
            let (mut one1, mut one2) = ([0.0; 10], [0.0; 10]);
            v1.forward(&obs[k * 60..(k + 1) * 60], &mut one1);
            v2.forward(&obs[k * 60..(k + 1) * 60], &mut one2);
            let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one1), bits(&a1[k * 10..(k + 1) * 10]), "v1 row {k}");
            assert_eq!(
                bits(&one2),
                bits(&a2[k * 10..(k + 1) * 10]),
                "v2 row {k} alone and in a run"
            );
        }
        // Version 3 does not exist: refused, naming the versions read.
        assert!(
            err(&version(wide.bytes(), 3))
                .contains("format version 3; this piste reads versions 1, 2 and 4")
        );
    }

    #[test]
    fn every_truncation_is_refused_with_a_reason() {
        let bytes = fencer().bytes();
        assert!(Actor::parse(&bytes).is_ok());
        for n in 0..bytes.len() {
            let e = err(&bytes[..n]);
            assert!(
                e.contains("truncated")
                    || e.contains("not a piste actor file")
                    || e.contains("checksum"),
                "at {n}: {e}"
            );
        }
    }

    #[test]
    fn every_flipped_byte_is_refused() {
        let bytes = fencer().bytes();
        // Every byte of a small file, so a single flipped bit anywhere is caught.
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            assert!(Actor::parse(&b).is_err(), "byte {i} flipped was accepted");
        }
        let mut b = bytes.clone();
        let n = b.len();
        b[n - 100] ^= 1;
        assert!(err(&b).contains("checksum"));
    }

    #[test]
    fn foreign_and_unsupported_files_are_refused() {
        assert!(err(b"PK\x03\x04 a zip file").contains("not a piste actor file"));
        assert!(err(b"").contains("not a piste actor file"));
        let mut v = fencer().bytes();
        v[8..12].copy_from_slice(&7u32.to_le_bytes());
        assert!(err(&v).contains("format version 7"));
        let mut v = fencer().bytes();
        v.push(0);
        assert!(err(&v).contains("unexpected bytes"));
    }

    #[test]
    fn hostile_lengths_are_capped_before_allocating() {
        // A huge metadata length.
        let mut v = MAGIC.to_vec();
        v.extend(FORMAT_VERSION.to_le_bytes());
        v.extend(u32::MAX.to_le_bytes());
        assert!(err(&v).contains("metadata of"));
        // Huge layer sizes and counts, each sealed with a valid checksum so only the caps can refuse them.
        let mut b = Builder::new(60, 10);
        b.n_ops = 1_000_000;
        assert!(err(&b.bytes()).contains("layers; at most"));
        let b = Builder::new(60, 10).op(1, &[]);
        let mut body = b.body();
        let at = body.len() - 1 - 80; // just after the dense tag: in, out follow
        body.truncate(at);
        body.extend(60u32.to_le_bytes());
        body.extend(u32::MAX.to_le_bytes());
        assert!(err(&seal(body)).contains("must be 1 to"));
        assert!(err(&Builder::new(0, 10).bytes()).contains("observation size is 0"));
        assert!(err(&Builder::new(u32::MAX, 10).bytes()).contains("must be 1 to"));
        // Many layers of the largest width stop at the parameter cap.
        let mut b = Builder::new(MAX_WIDTH as u32, MAX_WIDTH as u32);
        b.n_ops = 1;
        b.ops.push(1);
        b.ops.extend((MAX_WIDTH as u32).to_le_bytes());
        b.ops.extend((MAX_WIDTH as u32).to_le_bytes());
        assert!(err(&b.body()).contains("parameters"));
    }

    #[test]
    fn inconsistent_networks_are_refused() {
        let b = Builder::new(60, 10).dense(59, 10, |_, _| 0.0, |_| 0.0);
        assert!(err(&b.bytes()).contains("takes 59 inputs but receives 60"));
        let b = Builder::new(60, 10).dense(60, 9, |_, _| 0.0, |_| 0.0);
        assert!(err(&b.bytes()).contains("outputs 9 values"));
        let b = Builder::new(60, 10).dense(60, 10, |_, _| f32::NAN, |_| 0.0);
        assert!(err(&b.bytes()).contains("finite"));
        let b = Builder::new(10, 10).op(99, &[]);
        assert!(err(&b.bytes()).contains("unknown kind 99"));
        let b = Builder::new(10, 10).op(8, &[1.0, -1.0]);
        assert!(err(&b.bytes()).contains("empty range"));
        let mut b = Builder::new(10, 10);
        b.output = 3;
        assert!(err(&b.bytes()).contains("output mode 3"));
        let mut b = Builder::new(10, 10);
        b.low[4] = 5.0;
        assert!(err(&b.bytes()).contains("action 4's bounds"));
        let mut b = Builder::new(10, 10);
        b.metadata = b"[1, 2]".to_vec();
        assert!(err(&b.bytes()).contains("not a JSON object"));
        b.metadata = vec![0xff, 0xfe];
        assert!(err(&b.bytes()).contains("not valid JSON"));
    }
}
