//! Float32 evaluation of an actor network (format version 2) for a run of observations at once: each
//! dense layer is one matrix product over the run, blocked four observations by eight outputs so the
//! weights loaded for one block serve four observations from registers.
//!
//! Every output value is summed in the same order (the bias, then inputs 0, 1, ...) with a separate
//! multiply and add (Rust never fuses them into an FMA), whatever the run's length, the observation's
//! place in it and the machine's vector width: an env's action depends on its observation alone, so
//! results do not depend on the batch size, the number of threads, or the CPU.

use std::cell::RefCell;

use crate::actor::{Actor, Op, Output};

/// Outputs per block: one AVX register of float32.
const LANES: usize = 8;
/// Observations per block.
const ROWS: usize = 4;

#[derive(Debug, Clone)]
enum Layer {
    /// `w` holds column j (input j's weights to every output) at `j * pad`, zero-padded to `pad`, a
    /// multiple of `LANES`; `bias` is padded alike.
    Dense {
        n_in: usize,
        pad: usize,
        w: Vec<f32>,
        bias: Vec<f32>,
    },
    Tanh,
    Relu,
    LeakyRelu(f32),
    Elu(f32),
    Sigmoid,
    Silu,
    Clamp(f32, f32),
}

/// An actor's network laid out for float32 runs.
#[derive(Debug, Clone)]
pub struct Net32 {
    layers: Vec<Layer>,
    obs_dim: usize,
    output: Output,
    low: Vec<f64>,
    high: Vec<f64>,
    /// The widest activation row, padded: the stride of the scratch rows.
    stride: usize,
}

thread_local! {
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

impl Net32 {
    pub fn new(a: &Actor) -> Net32 {
        Net32::of_ops(&a.ops, a.obs_dim, a.output, &a.low, &a.high)
    }

    /// A network of some of an actor's ops (`in_dim` values in); `output`, `low` and `high` serve
    /// `forward` only (`forward_raw` leaves the values as the last op gives them).
    pub fn of_ops(ops: &[Op], in_dim: usize, output: Output, low: &[f64], high: &[f64]) -> Net32 {
        let pad_of = |n: usize| n.div_ceil(LANES) * LANES;
        let mut stride = pad_of(in_dim);
        // Parameters were float32 in the file: narrowing them back is exact.
        let layers = ops
            .iter()
            .map(|op| match op {
                Op::Dense { weights, bias } => {
                    let (n_out, n_in) = (weights.nrows(), weights.ncols());
                    let pad = pad_of(n_out);
                    stride = stride.max(pad);
                    let mut w = vec![0.0f32; n_in * pad];
                    for (j, col) in weights.as_slice().chunks_exact(n_out).enumerate() {
                        w[j * pad..j * pad + n_out].copy_from_slice(col);
                    }
                    let mut b = vec![0.0f32; pad];
                    b.iter_mut()
                        .zip(bias.iter())
                        .for_each(|(d, s)| *d = *s as f32);
                    Layer::Dense {
                        n_in,
                        pad,
                        w,
                        bias: b,
                    }
                }
                Op::Tanh => Layer::Tanh,
                Op::Relu => Layer::Relu,
                Op::LeakyRelu { slope } => Layer::LeakyRelu(*slope as f32),
                Op::Elu { alpha } => Layer::Elu(*alpha as f32),
                Op::Sigmoid => Layer::Sigmoid,
                Op::Silu => Layer::Silu,
                Op::Clamp { min, max } => Layer::Clamp(*min as f32, *max as f32),
            })
            .collect();
        Net32 {
            layers,
            obs_dim: in_dim,
            output,
            low: low.to_vec(),
            high: high.to_vec(),
            stride,
        }
    }

    /// The actions for `rows` observations (row-major, `obs_dim` each) into `out` (row-major,
    /// `act_dim` each). No randomness is involved.
    pub fn forward(&self, obs: &[f32], rows: usize, out: &mut [f64]) {
        let act_dim = self.low.len();
        debug_assert_eq!(out.len(), rows * act_dim);
        let mut outs = out.chunks_exact_mut(act_dim);
        self.forward_raw(obs, rows, |row| {
            let o = outs.next().expect("one output row per observation");
            for (j, o) in o.iter_mut().enumerate() {
                let (l, h, v) = (self.low[j], self.high[j], f64::from(row[j]));
                *o = match self.output {
                    Output::Clip => v.clamp(l, h),
                    Output::Unscale => l + 0.5 * (v + 1.0) * (h - l),
                };
            }
        });
    }

    /// The last op's values for each of `rows` observations, handed to `each` row by row in order
    /// (the row's slice may be longer than the last op's width: padding follows). The same bits as
    /// `forward` computes before mapping to the action bounds.
    pub fn forward_raw(&self, obs: &[f32], rows: usize, mut each: impl FnMut(&[f32])) {
        debug_assert_eq!(obs.len(), rows * self.obs_dim);
        let s = self.stride;
        SCRATCH.with(|cell| {
            let (a, b) = &mut *cell.borrow_mut();
            if a.len() < rows * s {
                a.resize(rows * s, 0.0);
                b.resize(rows * s, 0.0);
            }
            let (mut cur, mut next) = (a, b);
            for (dst, src) in cur.chunks_exact_mut(s).zip(obs.chunks_exact(self.obs_dim)) {
                dst[..self.obs_dim].copy_from_slice(src);
            }
            let mut width = self.obs_dim;
            for layer in &self.layers {
                let act = |cur: &mut Vec<f32>, f: &dyn Fn(f32) -> f32| {
                    for row in cur.chunks_exact_mut(s).take(rows) {
                        row[..width].iter_mut().for_each(|v| *v = f(*v));
                    }
                };
                match layer {
                    Layer::Dense { n_in, pad, w, bias } => {
                        dense(
                            w,
                            bias,
                            *n_in,
                            *pad,
                            &cur[..rows * s],
                            &mut next[..rows * s],
                            s,
                        );
                        std::mem::swap(&mut cur, &mut next);
                        width = *pad;
                    }
                    Layer::Tanh => act(cur, &f32::tanh),
                    Layer::Relu => act(cur, &|v| v.max(0.0)),
                    Layer::LeakyRelu(slope) => act(cur, &|v| if v < 0.0 { v * slope } else { v }),
                    Layer::Elu(alpha) => {
                        act(cur, &|v| if v <= 0.0 { alpha * v.exp_m1() } else { v })
                    }
                    Layer::Sigmoid => act(cur, &sigmoid),
                    Layer::Silu => act(cur, &|v| v * sigmoid(v)),
                    Layer::Clamp(min, max) => act(cur, &|v| v.clamp(*min, *max)),
                }
            }
            cur.chunks_exact(s).take(rows).for_each(&mut each);
        })
    }
}

fn sigmoid(v: f32) -> f32 {
    1.0 / (1.0 + (-v).exp())
}

/// `y = W x + b` for every row of `x` (stride `s`), W laid out as in `Layer::Dense`.
fn dense(w: &[f32], bias: &[f32], n_in: usize, pad: usize, x: &[f32], y: &mut [f32], s: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { dense_avx2(w, bias, n_in, pad, x, y, s) };
        }
    }
    dense_portable(w, bias, n_in, pad, x, y, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_avx2(
    w: &[f32],
    bias: &[f32],
    n_in: usize,
    pad: usize,
    x: &[f32],
    y: &mut [f32],
    s: usize,
) {
    dense_portable(w, bias, n_in, pad, x, y, s)
}

#[inline(always)]
fn dense_portable(
    w: &[f32],
    bias: &[f32],
    n_in: usize,
    pad: usize,
    x: &[f32],
    y: &mut [f32],
    s: usize,
) {
    let rows = x.len() / s;
    let mut r = 0;
    while r + ROWS <= rows {
        block::<ROWS>(
            w,
            bias,
            n_in,
            pad,
            &x[r * s..(r + ROWS) * s],
            &mut y[r * s..(r + ROWS) * s],
            s,
        );
        r += ROWS;
    }
    while r < rows {
        block::<1>(
            w,
            bias,
            n_in,
            pad,
            &x[r * s..(r + 1) * s],
            &mut y[r * s..(r + 1) * s],
            s,
        );
        r += 1;
    }
}

/// `R` rows at once, `LANES` outputs at a time: `R` accumulators stay in registers over all inputs.
#[inline(always)]
fn block<const R: usize>(
    w: &[f32],
    bias: &[f32],
    n_in: usize,
    pad: usize,
    x: &[f32],
    y: &mut [f32],
    s: usize,
) {
    for i in (0..pad).step_by(LANES) {
        let b: [f32; LANES] = bias[i..i + LANES].try_into().expect("padded bias");
        let mut acc = [b; R];
        for j in 0..n_in {
            let c: &[f32; LANES] = w[j * pad + i..j * pad + i + LANES]
                .try_into()
                .expect("padded column");
            for (k, a) in acc.iter_mut().enumerate() {
                let xj = x[k * s + j];
                for l in 0..LANES {
                    a[l] += c[l] * xj;
                }
            }
        }
        for (k, a) in acc.iter().enumerate() {
            y[k * s + i..k * s + i + LANES].copy_from_slice(a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_gives_the_same_bits_alone_and_at_any_place_in_a_run() {
        use rand::Rng as _;
        let mut rng = crate::rng::episode_rng(5, 0, 0, crate::rng::Stream::StartNoise);
        let (n_in, n_out) = (13usize, 10usize);
        let pad = n_out.div_ceil(LANES) * LANES;
        let mut w = vec![0.0f32; n_in * pad];
        for j in 0..n_in {
            for i in 0..n_out {
                w[j * pad + i] = rng.random_range(-1.0f32..1.0);
            }
        }
        let mut bias = vec![0.0f32; pad];
        bias[..n_out]
            .iter_mut()
            .for_each(|b| *b = rng.random_range(-1.0f32..1.0));
        let s = 16;
        let rows = 11;
        let x: Vec<f32> = (0..rows * s)
            .map(|k| {
                if k % s < n_in {
                    rng.random_range(-3.0f32..3.0)
                } else {
                    0.0
                }
            })
            .collect();
        let mut all = vec![0.0f32; rows * s];
        dense(&w, &bias, n_in, pad, &x, &mut all, s);
        let mut port = vec![0.0f32; rows * s];
        dense_portable(&w, &bias, n_in, pad, &x, &mut port, s);
        for r in 0..rows {
            let mut one = vec![0.0f32; s];
            dense(&w, &bias, n_in, pad, &x[r * s..(r + 1) * s], &mut one, s);
            // A plain loop in the documented order.
            let mut plain = bias.clone();
            for j in 0..n_in {
                for i in 0..pad {
                    plain[i] += w[j * pad + i] * x[r * s + j];
                }
            }
            let bits = |v: &[f32]| v[..n_out].iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&all[r * s..]),
                bits(&one),
                "row {r} in a run of {rows}"
            );
            assert_eq!(bits(&one), bits(&plain), "row {r} against a plain loop");
            assert_eq!(bits(&port[r * s..]), bits(&plain), "row {r}, portable path");
        }
    }
}
