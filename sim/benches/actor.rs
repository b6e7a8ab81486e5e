//! `make bench`, network part: the cost per observation of an in-engine checkpoint opponent (SB3's
//! default PPO actor, 60-64-64-10 tanh) evaluated for a run of B observations, by piste's float32
//! kernel (format 2), its float64 path (format 1), and the same layers through nalgebra's and
//! matrixmultiply's float32 matrix products. Medians of interleaved rounds.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use nalgebra::DMatrix;
use piste_sim::{Actor, Op};
use sha2::{Digest, Sha256};

fn actor(version: u32) -> Actor {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/checkpoint_v1/sparring_v1.piste-actor");
    let mut bytes = std::fs::read(path).expect("fixture actor");
    bytes.truncate(bytes.len() - 32);
    bytes[8..12].copy_from_slice(&version.to_le_bytes());
    let sum = Sha256::digest(&bytes);
    bytes.extend(sum);
    Actor::parse(&bytes).expect("parses")
}

/// The dense layers as (W out x in, bias) in float32.
fn layers(a: &Actor) -> Vec<(DMatrix<f32>, Vec<f32>)> {
    a.ops
        .iter()
        .filter_map(|op| match op {
            Op::Dense { weights, bias } => {
                Some((weights.clone(), bias.iter().map(|b| *b as f32).collect()))
            }
            _ => None,
        })
        .collect()
}

fn nalgebra_forward(l: &[(DMatrix<f32>, Vec<f32>)], x: &DMatrix<f32>) -> DMatrix<f32> {
    let mut h = x.clone();
    for (k, (w, b)) in l.iter().enumerate() {
        let mut y = w * &h;
        for mut col in y.column_iter_mut() {
            for (v, bi) in col.iter_mut().zip(b) {
                *v += bi;
                if k + 1 < l.len() {
                    *v = v.tanh();
                }
            }
        }
        h = y;
    }
    h
}

fn mm_forward(
    l: &[(DMatrix<f32>, Vec<f32>)],
    x: &[f32],
    rows: usize,
    bufs: &mut (Vec<f32>, Vec<f32>),
) {
    // Row-major activations (rows x width); W is column-major (out x in), so W^T is row-major.
    let (a, b) = bufs;
    a[..x.len()].copy_from_slice(x);
    let mut width = x.len() / rows;
    for (k, (w, bias)) in l.iter().enumerate() {
        let (n_out, n_in) = (w.nrows(), w.ncols());
        for r in 0..rows {
            b[r * n_out..(r + 1) * n_out].copy_from_slice(bias);
        }
        // SAFETY: the slices hold rows x n_in, n_in x n_out and rows x n_out values.
        unsafe {
            matrixmultiply::sgemm(
                rows,
                n_in,
                n_out,
                1.0,
                a.as_ptr(),
                width as isize,
                1,
                w.as_ptr(),
                n_out as isize,
                1,
                1.0,
                b.as_mut_ptr(),
                n_out as isize,
                1,
            );
        }
        if k + 1 < l.len() {
            b[..rows * n_out].iter_mut().for_each(|v| *v = v.tanh());
        }
        std::mem::swap(a, b);
        width = n_out;
    }
}

fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    t.elapsed().as_secs_f64() / reps as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let (v1, v2) = (actor(1), actor(2));
    let l = layers(&v2);
    println!(
        "in-engine network: SB3's default PPO actor (60-64-64-10 tanh); us per observation, median of 7 interleaved rounds"
    );
    println!(
        "{:>6} {:>14} {:>14} {:>14} {:>16}",
        "B", "piste f32", "piste f64 (v1)", "nalgebra f32", "matrixmultiply"
    );
    for rows in [1usize, 8, 16, 64] {
        let obs: Vec<f32> = (0..rows * 60)
            .map(|k| ((k * 37 % 101) as f32 - 50.0) * 0.02)
            .collect();
        let x = DMatrix::from_column_slice(60, rows, &obs);
        let mut out = vec![0.0f64; rows * 10];
        let mut bufs = (vec![0.0f32; rows * 64], vec![0.0f32; rows * 64]);
        let reps = 20_000 / rows;
        let mut r: [Vec<f64>; 4] = Default::default();
        for _ in 0..7 {
            r[0].push(time(reps, || {
                v2.forward_rows(black_box(&obs), rows, &mut out)
            }));
            r[1].push(time(reps, || {
                v1.forward_rows(black_box(&obs), rows, &mut out)
            }));
            r[2].push(time(reps, || {
                black_box(nalgebra_forward(&l, black_box(&x)));
            }));
            r[3].push(time(reps, || {
                mm_forward(&l, black_box(&obs), rows, &mut bufs)
            }));
        }
        let m: Vec<f64> = r
            .into_iter()
            .map(|v| median(v) * 1e6 / rows as f64)
            .collect();
        println!(
            "{rows:>6} {:>14.2} {:>14.2} {:>14.2} {:>16.2}",
            m[0], m[1], m[2], m[3]
        );
    }
}
