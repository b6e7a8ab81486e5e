//! Tests of the evaluator's kernel: every path and every place in a run gives the bits of a plain
//! loop in the documented order, in float32 and in float64.

use rand::Rng as _;

use super::*;

/// A padded layer of random weights (n_in columns of `pad`) and its padded bias, in `T`.
fn layer<T: Scalar>(n_in: usize, n_out: usize, seed: u64) -> (Vec<f32>, Vec<T>, usize) {
    let mut rng = crate::rng::episode_rng(seed, 0, 0, crate::rng::Stream::StartNoise);
    let pad = n_out.div_ceil(LANES) * LANES;
    let mut w = vec![0.0f32; n_in * pad];
    for j in 0..n_in {
        for i in 0..n_out {
            w[j * pad + i] = rng.random_range(-1.0f32..1.0);
        }
    }
    let mut bias = vec![T::ZERO; pad];
    bias[..n_out]
        .iter_mut()
        .for_each(|b| *b = T::of_f32(rng.random_range(-1.0f32..1.0)));
    (w, bias, pad)
}

/// `rows` inputs of `n_in` values at stride `s` (the rest zero).
fn inputs<T: Scalar>(n_in: usize, rows: usize, s: usize, seed: u64) -> Vec<T> {
    let mut rng = crate::rng::episode_rng(seed, 1, 0, crate::rng::Stream::StartNoise);
    (0..rows * s)
        .map(|k| {
            if k % s < n_in {
                T::of_f64(rng.random_range(-3.0..3.0))
            } else {
                T::ZERO
            }
        })
        .collect()
}

/// Checks that the vector path, the portable path and each row alone give a plain loop's bits.
fn check<T: Scalar>(n_in: usize, n_out: usize, rows: usize, bits: impl Fn(T) -> u64) {
    let (w, bias, pad) = layer::<T>(n_in, n_out, (n_in * 1000 + n_out) as u64);
    let s = pad.max(n_in.div_ceil(LANES) * LANES);
    let x = inputs::<T>(n_in, rows, s, n_in as u64);
    let mut all = vec![T::ZERO; rows * s];
    dense(&w, &bias, n_in, pad, &x, &mut all, s);
    let mut port = vec![T::ZERO; rows * s];
    dense_portable(&w, &bias, n_in, pad, &x, &mut port, s);
    let bits = |v: &[T]| v[..n_out].iter().map(|f| bits(*f)).collect::<Vec<_>>();
    for r in 0..rows {
        let mut one = vec![T::ZERO; s];
        dense(&w, &bias, n_in, pad, &x[r * s..(r + 1) * s], &mut one, s);
        // A plain loop in the documented order.
        let mut plain = bias.clone();
        for j in 0..n_in {
            for i in 0..pad {
                plain[i] += T::of_f32(w[j * pad + i]) * x[r * s + j];
            }
        }
        let at = format!("{n_in}x{n_out}, row {r} of {rows}");
        assert_eq!(bits(&all[r * s..]), bits(&one), "{at} alone and in a run");
        assert_eq!(bits(&one), bits(&plain), "{at} against a plain loop");
        assert_eq!(bits(&port[r * s..]), bits(&plain), "{at}, portable path");
    }
}

#[test]
fn a_row_gives_the_same_bits_alone_and_at_any_place_in_a_run() {
    for (n_in, n_out) in [(13, 10), (60, 256), (7, 3), (1, 1), (256, 10)] {
        check::<f32>(n_in, n_out, 11, |v| u64::from(v.to_bits()));
        check::<f64>(n_in, n_out, 11, f64::to_bits);
    }
}
