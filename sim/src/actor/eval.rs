//! The evaluator of an actor's network, one generic core for both float types a file is played in:
//! float32 for format versions 2 and 4, float64 for version 1 (see the module docs of `actor`). A run
//! of observations goes through at once: each dense layer is one matrix product over the run, blocked
//! four observations by eight outputs so the weights loaded for one block serve four observations
//! from registers.
//!
//! Weights stay float32 in memory whatever the type the network runs in (their exact stored values,
//! which widen to float64 without rounding): half the memory traffic of float64, which bounds a wide
//! layer's cost. Every output value is summed in the same order (the bias, then inputs 0, 1, ...)
//! with a separate multiply and add (Rust never fuses them into an FMA), whatever the run's length,
//! the observation's place in it and the machine's vector width: an env's action depends on its
//! observation alone, so results do not depend on the batch size, the number of threads, or the CPU.

use std::cell::RefCell;
use std::ops::{Add, AddAssign, Div, Mul, Neg};

use super::network::{Op, Output};

/// Outputs per block: one AVX register of float32.
const LANES: usize = 8;
/// Observations per block.
const ROWS: usize = 4;

/// A float type a network runs in.
pub(crate) trait Scalar:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + std::fmt::Debug
    + Send
    + Sync
    + 'static
{
    const ZERO: Self;
    const ONE: Self;
    /// A stored float32 value (a weight, an observation): exact for both types.
    fn of_f32(v: f32) -> Self;
    /// A parameter parsed as float64 from a float32 in the file: exact for both types.
    fn of_f64(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn tanh(self) -> Self;
    fn exp(self) -> Self;
    fn exp_m1(self) -> Self;
    fn max(self, other: Self) -> Self;
    fn clamp(self, min: Self, max: Self) -> Self;
    /// This thread's two ping-pong buffers of this type, so a step allocates nothing once they have
    /// grown (networks of one type evaluated one after the other share them).
    fn with_scratch<R>(f: impl FnOnce(&mut Vec<Self>, &mut Vec<Self>) -> R) -> R;
}

macro_rules! scalar {
    ($t:ty, $scratch:ident) => {
        thread_local! {
            static $scratch: RefCell<(Vec<$t>, Vec<$t>)> = const { RefCell::new((Vec::new(), Vec::new())) };
        }
        impl Scalar for $t {
            const ZERO: $t = 0.0;
            const ONE: $t = 1.0;
            #[inline(always)]
            fn of_f32(v: f32) -> $t {
                v as $t
            }
            #[inline(always)]
            fn of_f64(v: f64) -> $t {
                v as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn tanh(self) -> $t {
                <$t>::tanh(self)
            }
            #[inline(always)]
            fn exp(self) -> $t {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn exp_m1(self) -> $t {
                <$t>::exp_m1(self)
            }
            #[inline(always)]
            fn max(self, other: $t) -> $t {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn clamp(self, min: $t, max: $t) -> $t {
                <$t>::clamp(self, min, max)
            }
            fn with_scratch<R>(f: impl FnOnce(&mut Vec<$t>, &mut Vec<$t>) -> R) -> R {
                $scratch.with(|cell| {
                    let (a, b) = &mut *cell.borrow_mut();
                    f(a, b)
                })
            }
        }
    };
}

scalar!(f32, SCRATCH32);
scalar!(f64, SCRATCH64);

/// The element-wise layers: the one table of what each computes (torch's definitions).
#[derive(Debug, Clone, Copy)]
enum Activation<T> {
    Tanh,
    Relu,
    /// `x` if positive, else `slope * x`.
    LeakyRelu(T),
    /// `x` if positive, else `alpha * (exp(x) - 1)`.
    Elu(T),
    Sigmoid,
    /// `x * sigmoid(x)`.
    Silu,
    /// Each value clamped to [min, max].
    Clamp(T, T),
}

impl<T: Scalar> Activation<T> {
    /// Applies the layer to `xs` in place.
    fn apply(self, xs: &mut [T]) {
        let sigmoid = |v: T| T::ONE / (T::ONE + (-v).exp());
        match self {
            Activation::Tanh => xs.iter_mut().for_each(|v| *v = v.tanh()),
            Activation::Relu => xs.iter_mut().for_each(|v| *v = v.max(T::ZERO)),
            Activation::LeakyRelu(slope) => xs.iter_mut().for_each(|v| {
                if *v < T::ZERO {
                    *v = *v * slope
                }
            }),
            Activation::Elu(alpha) => xs.iter_mut().for_each(|v| {
                if *v <= T::ZERO {
                    *v = alpha * v.exp_m1()
                }
            }),
            Activation::Sigmoid => xs.iter_mut().for_each(|v| *v = sigmoid(*v)),
            Activation::Silu => xs.iter_mut().for_each(|v| *v = *v * sigmoid(*v)),
            Activation::Clamp(min, max) => xs.iter_mut().for_each(|v| *v = v.clamp(min, max)),
        }
    }
}

#[derive(Debug, Clone)]
enum Layer<T> {
    /// `w` holds column j (input j's weights to every output) at `j * pad`, zero-padded to `pad`, a
    /// multiple of `LANES`; `bias` is padded alike.
    Dense {
        n_in: usize,
        pad: usize,
        w: Vec<f32>,
        bias: Vec<T>,
    },
    Map(Activation<T>),
}

/// An actor's network laid out for runs of observations in `T`.
#[derive(Debug, Clone)]
pub(crate) struct Net<T> {
    layers: Vec<Layer<T>>,
    obs_dim: usize,
    output: Output,
    low: Vec<f64>,
    high: Vec<f64>,
    /// The widest activation row, padded: the stride of the scratch rows.
    stride: usize,
}

impl<T: Scalar> Net<T> {
    /// A network of some of an actor's ops (`in_dim` values in); `output`, `low` and `high` serve
    /// `forward` only (`forward_raw` leaves the values as the last op gives them).
    pub(crate) fn of_ops(
        ops: &[Op],
        in_dim: usize,
        output: Output,
        low: &[f64],
        high: &[f64],
    ) -> Net<T> {
        let pad_of = |n: usize| n.div_ceil(LANES) * LANES;
        let mut stride = pad_of(in_dim);
        // Parameters were float32 in the file: `of_f64` is exact.
        let layers = ops
            .iter()
            .map(|op| {
                Layer::Map(match op {
                    Op::Dense { weights, bias } => {
                        let (n_out, n_in) = (weights.nrows(), weights.ncols());
                        let pad = pad_of(n_out);
                        stride = stride.max(pad);
                        let mut w = vec![0.0f32; n_in * pad];
                        for (j, col) in weights.as_slice().chunks_exact(n_out).enumerate() {
                            w[j * pad..j * pad + n_out].copy_from_slice(col);
                        }
                        let mut b = vec![T::ZERO; pad];
                        b.iter_mut()
                            .zip(bias.iter())
                            .for_each(|(d, s)| *d = T::of_f64(*s));
                        return Layer::Dense {
                            n_in,
                            pad,
                            w,
                            bias: b,
                        };
                    }
                    Op::Tanh => Activation::Tanh,
                    Op::Relu => Activation::Relu,
                    Op::LeakyRelu { slope } => Activation::LeakyRelu(T::of_f64(*slope)),
                    Op::Elu { alpha } => Activation::Elu(T::of_f64(*alpha)),
                    Op::Sigmoid => Activation::Sigmoid,
                    Op::Silu => Activation::Silu,
                    Op::Clamp { min, max } => Activation::Clamp(T::of_f64(*min), T::of_f64(*max)),
                })
            })
            .collect();
        Net {
            layers,
            obs_dim: in_dim,
            output,
            low: low.to_vec(),
            high: high.to_vec(),
            stride,
        }
    }

    /// The actions for `rows` observations (row-major, `obs_dim` each) into `out` (row-major,
    /// `act_dim` each), mapped to the action bounds in float64. No randomness is involved.
    pub(crate) fn forward(&self, obs: &[f32], rows: usize, out: &mut [f64]) {
        let act_dim = self.low.len();
        debug_assert_eq!(out.len(), rows * act_dim);
        let mut outs = out.chunks_exact_mut(act_dim);
        self.forward_raw(obs, rows, |row| {
            let o = outs.next().expect("one output row per observation");
            for (j, o) in o.iter_mut().enumerate() {
                let (l, h, v) = (self.low[j], self.high[j], row[j].to_f64());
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
    pub(crate) fn forward_raw(&self, obs: &[f32], rows: usize, mut each: impl FnMut(&[T])) {
        debug_assert_eq!(obs.len(), rows * self.obs_dim);
        let s = self.stride;
        T::with_scratch(|a, b| {
            if a.len() < rows * s {
                a.resize(rows * s, T::ZERO);
                b.resize(rows * s, T::ZERO);
            }
            let (mut cur, mut next) = (a, b);
            for (dst, src) in cur.chunks_exact_mut(s).zip(obs.chunks_exact(self.obs_dim)) {
                dst.iter_mut()
                    .zip(src)
                    .for_each(|(d, o)| *d = T::of_f32(*o));
            }
            let mut width = self.obs_dim;
            for layer in &self.layers {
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
                    Layer::Map(f) => {
                        for row in cur.chunks_exact_mut(s).take(rows) {
                            f.apply(&mut row[..width]);
                        }
                    }
                }
            }
            cur.chunks_exact(s).take(rows).for_each(&mut each);
        })
    }
}

/// `y = W x + b` for every row of `x` (stride `s`), W laid out as in `Layer::Dense`.
fn dense<T: Scalar>(
    w: &[f32],
    bias: &[T],
    n_in: usize,
    pad: usize,
    x: &[T],
    y: &mut [T],
    s: usize,
) {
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
unsafe fn dense_avx2<T: Scalar>(
    w: &[f32],
    bias: &[T],
    n_in: usize,
    pad: usize,
    x: &[T],
    y: &mut [T],
    s: usize,
) {
    dense_portable(w, bias, n_in, pad, x, y, s)
}

#[inline(always)]
fn dense_portable<T: Scalar>(
    w: &[f32],
    bias: &[T],
    n_in: usize,
    pad: usize,
    x: &[T],
    y: &mut [T],
    s: usize,
) {
    let rows = x.len() / s;
    let mut r = 0;
    while r + ROWS <= rows {
        block::<T, ROWS>(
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
        block::<T, 1>(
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
fn block<T: Scalar, const R: usize>(
    w: &[f32],
    bias: &[T],
    n_in: usize,
    pad: usize,
    x: &[T],
    y: &mut [T],
    s: usize,
) {
    for i in (0..pad).step_by(LANES) {
        let b: [T; LANES] = bias[i..i + LANES].try_into().expect("padded bias");
        let mut acc = [b; R];
        for j in 0..n_in {
            let c: &[f32; LANES] = w[j * pad + i..j * pad + i + LANES]
                .try_into()
                .expect("padded column");
            for (k, a) in acc.iter_mut().enumerate() {
                let xj = x[k * s + j];
                for l in 0..LANES {
                    a[l] += T::of_f32(c[l]) * xj;
                }
            }
        }
        for (k, a) in acc.iter().enumerate() {
            y[k * s + i..k * s + i + LANES].copy_from_slice(a);
        }
    }
}

#[cfg(test)]
#[path = "eval_tests.rs"]
mod tests;
