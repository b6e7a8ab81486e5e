//! Action distributions of actor files (format version 4): what a sampled player draws its controls
//! from, as stable-baselines3's `predict(deterministic=False)` does, with the engine's seeded draws.
//!
//! - PPO and A2C (`DiagGaussianDistribution`): u ~ N(mean(obs), exp(log_std)^2) per action, log_std
//!   a state-independent parameter; the action is u clipped to the action bounds.
//! - SAC (`SquashedDiagGaussianDistribution`): the actor's latent feeds two heads, the mean mu and
//!   log_std (clamped to [min, max], SB3's [-20, 2]); u ~ N(mu, exp(log_std)^2), the action is
//!   tanh(u) mapped from [-1, 1] to the bounds.
//! - TD3 and DDPG have none: SB3's `predict` is deterministic for them whatever it is asked, and so is
//!   a sampled player here (the evaluation says so beside its table).
//!
//! The draws: each step, an env's player takes `act_dim` standard normal values from its own stream
//! (seeded per seed, env, episode and side; `rng::Stream::LeftPolicy` / `RightPolicy`), made in pairs
//! by Box-Muller from two uniform doubles (z0 = r cos t, z1 = r sin t, r = sqrt(-2 ln(1 - u1)),
//! t = 2 pi u2). The networks run in float32 as in deterministic play; the draw is applied in float64.
//!
//! File layout, after the action bounds: a kind byte, 0 none, 1 Gaussian (then `act_dim` float32
//! log_std values), 2 squashed Gaussian (then the latent's op count (u32), the log_std head as a
//! dense layer (in u32, out u32, weights, biases) and log_std's clamp (min, max float32)).

use rand::Rng as _;

use super::eval::Net;
use super::format::Reader;
use super::network::{Actor, Op, Output};
use crate::error::ActorFormatError;
use crate::rng::Rng;

/// What an actor file says its policy's action distribution is.
#[derive(Debug, Clone)]
pub enum Distribution {
    /// No distribution (TD3, DDPG, gSDE policies, files before version 4).
    None,
    /// PPO, A2C: state-independent log standard deviations, one per action.
    Gaussian { log_std: Vec<f64> },
    /// SAC: the latent is `ops[..latent_ops]`; log_std = clamp(head(latent), min, max).
    Squashed {
        latent_ops: usize,
        head: Op,
        min: f64,
        max: f64,
    },
}

impl Distribution {
    pub fn name(&self) -> &'static str {
        match self {
            Distribution::None => "none",
            Distribution::Gaussian { .. } => "gaussian",
            Distribution::Squashed { .. } => "squashed_gaussian",
        }
    }
}

/// Reads the distribution section of a version-4 file, checked against the network it follows.
pub(crate) fn parse(
    r: &mut Reader<'_>,
    ops: &[Op],
    obs_dim: usize,
    act_dim: usize,
    output: Output,
) -> Result<Distribution, ActorFormatError> {
    match r.u8("the distribution kind")? {
        0 => Ok(Distribution::None),
        1 => {
            if output != Output::Clip {
                return Err(ActorFormatError::GaussianOutput);
            }
            Ok(Distribution::Gaussian {
                log_std: r.f32s(act_dim, "the log standard deviations")?,
            })
        }
        2 => {
            let k = r.u32("the latent's layer count")? as usize;
            if output != Output::Unscale
                || k == 0
                || k + 1 >= ops.len()
                || !matches!(ops.last(), Some(Op::Tanh))
            {
                return Err(ActorFormatError::SquashedShape {
                    latent: k,
                    max_latent: ops.len().saturating_sub(2),
                });
            }
            let width = ops[..k].iter().fold(obs_dim, |w, op| {
                if let Op::Dense { bias, .. } = op {
                    bias.len()
                } else {
                    w
                }
            });
            let n_in = r.dim("the log_std head's input size")?;
            let n_out = r.dim("the log_std head's output size")?;
            if n_in != width || n_out != act_dim {
                return Err(ActorFormatError::LogStdHead {
                    found_in: n_in,
                    found_out: n_out,
                    expected_in: width,
                    expected_out: act_dim,
                });
            }
            let w = r.f32s_exact(n_in * n_out, "the log_std head's weights")?;
            let b = r.f32s(n_out, "the log_std head's biases")?;
            let head = Op::Dense {
                weights: nalgebra::DMatrix::from_row_slice(n_out, n_in, &w),
                bias: nalgebra::DVector::from_vec(b),
            };
            let min = r.f32("log_std's minimum")?;
            let max = r.f32("log_std's maximum")?;
            if min > max {
                return Err(ActorFormatError::EmptyLogStd { min, max });
            }
            Ok(Distribution::Squashed {
                latent_ops: k,
                head,
                min,
                max,
            })
        }
        found => Err(ActorFormatError::UnknownDistribution { found }),
    }
}

/// `out.len()` standard normal values from `rng`, by Box-Muller in pairs (see the module docs).
pub fn standard_normals(rng: &mut Rng, out: &mut [f64]) {
    for pair in out.chunks_mut(2) {
        let (u1, u2) = (rng.random::<f64>(), rng.random::<f64>());
        let r = (-2.0 * (1.0 - u1).ln()).sqrt();
        let t = std::f64::consts::TAU * u2;
        pair[0] = r * t.cos();
        if let Some(z1) = pair.get_mut(1) {
            *z1 = r * t.sin();
        }
    }
}

#[derive(Debug, Clone)]
enum Kind {
    Gaussian {
        mean: Net<f32>,
        std: Vec<f64>,
    },
    Squashed {
        latent: Net<f32>,
        latent_width: usize,
        mu: Net<f32>,
        head: Net<f32>,
        min: f64,
        max: f64,
    },
}

/// An actor's distribution laid out for sampling runs of observations.
#[derive(Debug, Clone)]
pub struct Sampler {
    kind: Kind,
    act_dim: usize,
    low: Vec<f64>,
    high: Vec<f64>,
}

/// Why an actor has no sampler: it then plays deterministically.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NoDistribution {
    /// A file of a format version before distributions were exported.
    #[error(
        "its actor file (format version {version}) holds no action distribution; re-export the checkpoint \
         (piste.checkpoint.export_actor) to sample it"
    )]
    OldFormat { version: u32 },
    /// An algorithm whose actor is deterministic (SB3's `predict` is too).
    #[error(
        "a {algorithm} actor has no action distribution (SB3's predict is deterministic for it too)"
    )]
    Deterministic { algorithm: String },
}

impl Sampler {
    /// The sampler of an actor, or why it has none (naming the algorithm or the version).
    pub fn new(a: &Actor) -> Result<Sampler, NoDistribution> {
        let algorithm = a
            .metadata
            .get("algorithm")
            .and_then(|v| v.as_str())
            .unwrap_or("this")
            .to_string();
        let net = |ops: &[Op], n_in: usize| Net::of_ops(ops, n_in, a.output, &a.low, &a.high);
        let kind = match &a.distribution {
            Distribution::None if a.version < 4 => {
                return Err(NoDistribution::OldFormat { version: a.version });
            }
            Distribution::None => {
                return Err(NoDistribution::Deterministic { algorithm });
            }
            Distribution::Gaussian { log_std } => Kind::Gaussian {
                mean: net(&a.ops, a.obs_dim),
                std: log_std.iter().map(|v| v.exp()).collect(),
            },
            Distribution::Squashed {
                latent_ops,
                head,
                min,
                max,
            } => {
                let k = *latent_ops;
                let latent_width = a.ops[..k].iter().fold(a.obs_dim, |w, op| {
                    if let Op::Dense { bias, .. } = op {
                        bias.len()
                    } else {
                        w
                    }
                });
                Kind::Squashed {
                    latent: net(&a.ops[..k], a.obs_dim),
                    latent_width,
                    // Without the final tanh: the Gaussian's mean is its input.
                    mu: net(&a.ops[k..a.ops.len() - 1], latent_width),
                    head: net(std::slice::from_ref(head), latent_width),
                    min: *min,
                    max: *max,
                }
            }
        };
        Ok(Sampler {
            kind,
            act_dim: a.act_dim,
            low: a.low.clone(),
            high: a.high.clone(),
        })
    }

    /// Sampled actions for `rows` observations into `out` (`act_dim` per row); `draw(k, eps)` fills
    /// row k's standard normal values (`act_dim` of them).
    pub fn sample_rows(
        &self,
        obs: &[f32],
        rows: usize,
        out: &mut [f64],
        mut draw: impl FnMut(usize, &mut [f64]),
    ) {
        let n = self.act_dim;
        debug_assert_eq!(out.len(), rows * n);
        let mut eps = vec![0.0f64; n];
        match &self.kind {
            Kind::Gaussian { mean, std } => {
                raw_into(mean, obs, rows, n, out);
                for (k, row) in out.chunks_exact_mut(n).enumerate() {
                    draw(k, &mut eps);
                    for (j, v) in row.iter_mut().enumerate() {
                        *v = (*v + std[j] * eps[j]).clamp(self.low[j], self.high[j]);
                    }
                }
            }
            Kind::Squashed {
                latent,
                latent_width,
                mu,
                head,
                min,
                max,
            } => {
                let w = *latent_width;
                // Each network's run ends before the next starts (they share the float32 scratch).
                let mut lat = vec![0.0f32; rows * w];
                let mut at = lat.chunks_exact_mut(w);
                latent.forward_raw(obs, rows, |r| {
                    at.next()
                        .expect("a latent row per observation")
                        .copy_from_slice(&r[..w])
                });
                let mut log_std = vec![0.0f64; rows * n];
                raw_into(mu, &lat, rows, n, out);
                raw_into(head, &lat, rows, n, &mut log_std);
                for (k, (row, ls)) in out
                    .chunks_exact_mut(n)
                    .zip(log_std.chunks_exact(n))
                    .enumerate()
                {
                    draw(k, &mut eps);
                    for (j, v) in row.iter_mut().enumerate() {
                        let a = (*v + ls[j].clamp(*min, *max).exp() * eps[j]).tanh();
                        *v = self.low[j] + 0.5 * (a + 1.0) * (self.high[j] - self.low[j]);
                    }
                }
            }
        }
    }
}

/// A network's raw outputs (`n` per row), widened to float64.
fn raw_into(net: &Net<f32>, x: &[f32], rows: usize, n: usize, out: &mut [f64]) {
    let mut at = out.chunks_exact_mut(n);
    net.forward_raw(x, rows, |r| {
        for (o, v) in at
            .next()
            .expect("an output row per observation")
            .iter_mut()
            .zip(r)
        {
            *o = f64::from(*v);
        }
    });
}

#[cfg(test)]
#[path = "distribution_tests.rs"]
mod tests;
