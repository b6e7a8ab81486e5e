use sha2::{Digest, Sha256};

use super::*;
use crate::actor::format::MAGIC;
use crate::rng::{Stream, episode_rng};

/// A version-4 actor file: `ops` (raw op bytes, `n_ops` of them), then `dist` (the distribution section).
/// Eight values, one per part of the file, read in file order.
#[allow(clippy::too_many_arguments)]
fn file(
    obs: u32,
    act: u32,
    n_ops: u32,
    ops: &[u8],
    output: u8,
    bounds: (f32, f32),
    dist: &[u8],
    version: u32,
) -> Vec<u8> {
    let meta = br#"{"algorithm":"TEST"}"#;
    let mut v = MAGIC.to_vec();
    v.extend(version.to_le_bytes());
    v.extend((meta.len() as u32).to_le_bytes());
    v.extend(meta);
    v.extend(obs.to_le_bytes());
    v.extend(act.to_le_bytes());
    v.extend(n_ops.to_le_bytes());
    v.extend(ops);
    v.push(output);
    for _ in 0..act {
        v.extend(bounds.0.to_le_bytes());
    }
    for _ in 0..act {
        v.extend(bounds.1.to_le_bytes());
    }
    if version >= 4 {
        v.extend(dist);
    }
    let d = Sha256::digest(&v);
    v.extend(d);
    v
}

fn dense(n_in: u32, n_out: u32, w: &[f32], b: &[f32]) -> Vec<u8> {
    let mut v = vec![1u8];
    v.extend(n_in.to_le_bytes());
    v.extend(n_out.to_le_bytes());
    w.iter().chain(b).for_each(|x| v.extend(x.to_le_bytes()));
    v
}

fn f32s(xs: &[f32]) -> Vec<u8> {
    xs.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// obs (2) -> Linear -> 2 actions, bounds [-1, 1], log_std (-1, 0.5).
fn gaussian() -> Vec<u8> {
    let ops = dense(2, 2, &[1.0, 0.5, -0.25, 2.0], &[0.1, -0.2]);
    let mut dist = vec![1u8];
    dist.extend(f32s(&[-1.0, 0.5]));
    file(2, 2, 1, &ops, 1, (-1.0, 1.0), &dist, 4)
}

/// SAC's layout: latent = relu(Linear 2->3), mu = Linear 3->2, tanh; log_std head Linear 3->2.
fn squashed(min: f32, max: f32) -> Vec<u8> {
    let mut ops = dense(2, 3, &[1.0, 0.0, 0.0, 1.0, 0.5, -0.5], &[0.0, 0.1, 0.2]);
    ops.push(3);
    ops.extend(dense(
        3,
        2,
        &[0.3, -0.2, 0.1, 0.0, 0.4, -0.6],
        &[0.05, -0.05],
    ));
    ops.push(2);
    let mut dist = vec![2u8];
    dist.extend(2u32.to_le_bytes());
    dist.extend(dense(3, 2, &[0.5, 0.5, 0.0, -1.0, 0.0, 2.0], &[-0.5, 0.0])[1..].to_vec());
    dist.extend(f32s(&[min, max]));
    file(2, 2, 4, &ops, 2, (-2.0, 4.0), &dist, 4)
}

#[test]
fn the_gaussian_is_the_deterministic_mean_plus_std_times_the_draw_clipped() {
    let a = Actor::parse(&gaussian()).unwrap();
    assert_eq!(a.distribution.name(), "gaussian");
    let s = Sampler::new(&a).unwrap();
    let x = [0.4f32, -0.3];
    let mean = [1.0 * 0.4 + 0.5 * -0.3 + 0.1, -0.25 * 0.4 + 2.0 * -0.3 - 0.2];
    let mut det = [0.0; 2];
    a.forward(&x, &mut det);
    assert!(
        (det[0] - mean[0]).abs() < 1e-6 && (det[1] - mean[1]).abs() < 1e-6,
        "{det:?}"
    );
    for eps in [[0.0, 0.0], [1.5, -0.3], [-4.0, 4.0]] {
        let mut out = [0.0; 2];
        s.sample_rows(&x, 1, &mut out, |k, e| {
            assert_eq!(k, 0);
            e.copy_from_slice(&eps)
        });
        for j in 0..2 {
            let std = [(-1.0f64).exp(), 0.5f64.exp()][j];
            let want = (f64::from(mean[j] as f32) + std * eps[j]).clamp(-1.0, 1.0);
            assert!(
                (out[j] - want).abs() < 1e-6,
                "eps {eps:?}: {out:?} against {want}"
            );
        }
    }
}

#[test]
fn the_squashed_gaussian_follows_sac() {
    let a = Actor::parse(&squashed(-20.0, 2.0)).unwrap();
    let s = Sampler::new(&a).unwrap();
    let x = [0.7f32, -0.2];
    let lat = [
        0.7f64.max(0.0),
        (-0.2f64 + 0.1).max(0.0),
        (0.35f64 + 0.1 + 0.2).max(0.0),
    ];
    let mu = [
        0.3 * lat[0] - 0.2 * lat[1] + 0.1 * lat[2] + 0.05,
        0.4 * lat[1] - 0.6 * lat[2] - 0.05,
    ];
    let ls = [0.5 * lat[0] + 0.5 * lat[1] - 0.5, -lat[0] + 2.0 * lat[2]];
    let eps = [0.8, -1.1];
    let mut out = [0.0; 2];
    s.sample_rows(&x, 1, &mut out, |_, e| e.copy_from_slice(&eps));
    let mut det = [0.0; 2];
    a.forward(&x, &mut det);
    for j in 0..2 {
        let t = (mu[j] + ls[j].clamp(-20.0, 2.0).exp() * eps[j]).tanh();
        let want = -2.0 + 0.5 * (t + 1.0) * 6.0;
        assert!((out[j] - want).abs() < 1e-5, "{out:?} against {want}");
        // With no draw the sample is the deterministic action.
        assert!((det[j] - (-2.0 + 0.5 * (mu[j].tanh() + 1.0) * 6.0)).abs() < 1e-5);
    }
    // The clamp of log_std applies.
    let tight = Sampler::new(&Actor::parse(&squashed(-1.0, -1.0)).unwrap()).unwrap();
    tight.sample_rows(&x, 1, &mut out, |_, e| e.copy_from_slice(&eps));
    let want = -2.0 + 0.5 * ((mu[0] + (-1.0f64).exp() * eps[0]).tanh() + 1.0) * 6.0;
    assert!((out[0] - want).abs() < 1e-5);
}

#[test]
fn a_run_of_rows_samples_each_row_as_alone() {
    let s = Sampler::new(&Actor::parse(&squashed(-20.0, 2.0)).unwrap()).unwrap();
    let obs: Vec<f32> = (0..14).map(|k| (k as f32 * 0.37).sin()).collect();
    let mut all = vec![0.0; 14];
    s.sample_rows(&obs, 7, &mut all, |k, e| {
        standard_normals(&mut episode_rng(3, k as u64, 0, Stream::LeftPolicy), e)
    });
    for k in 0..7 {
        let mut one = [0.0; 2];
        s.sample_rows(&obs[2 * k..2 * k + 2], 1, &mut one, |_, e| {
            standard_normals(&mut episode_rng(3, k as u64, 0, Stream::LeftPolicy), e)
        });
        assert_eq!(
            one.map(f64::to_bits),
            [all[2 * k].to_bits(), all[2 * k + 1].to_bits()],
            "row {k}"
        );
    }
}

#[test]
fn the_draws_are_standard_normal_and_seeded() {
    let mut rng = episode_rng(1, 0, 0, Stream::LeftPolicy);
    let mut z = vec![0.0; 200_001];
    standard_normals(&mut rng, &mut z);
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let within1 = z.iter().filter(|v| v.abs() < 1.0).count() as f64 / n;
    // 5 standard errors: mean 0 (se 0.0022), variance 1 (se 0.0032), P(|z| < 1) = 0.6827 (se 0.001).
    assert!(
        mean.abs() < 0.011 && (var - 1.0).abs() < 0.016 && (within1 - 0.6827).abs() < 0.005,
        "{mean} {var} {within1}"
    );
    let draw = |seed| {
        let mut v = [0.0; 10];
        standard_normals(&mut episode_rng(seed, 0, 0, Stream::LeftPolicy), &mut v);
        v
    };
    assert_eq!(draw(5), draw(5));
    assert_ne!(draw(5), draw(6));
}

#[test]
fn files_without_a_distribution_say_why_they_cannot_sample() {
    let ops = dense(2, 2, &[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]);
    let none = Actor::parse(&file(2, 2, 1, &ops, 2, (-1.0, 1.0), &[0], 4)).unwrap();
    assert!(
        Sampler::new(&none)
            .unwrap_err()
            .to_string()
            .contains("a TEST actor has no action distribution")
    );
    let v2 = Actor::parse(&file(2, 2, 1, &ops, 1, (-1.0, 1.0), &[], 2)).unwrap();
    assert!(matches!(v2.distribution, Distribution::None));
    assert!(
        Sampler::new(&v2)
            .unwrap_err()
            .to_string()
            .contains("format version 2) holds no action distribution; re-export")
    );
}

#[test]
fn malformed_distributions_are_refused_with_a_reason() {
    let ops = dense(2, 2, &[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]);
    let err = |b: Vec<u8>| Actor::parse(&b).expect_err("should be refused").to_string();
    assert!(
        err(file(2, 2, 1, &ops, 1, (-1.0, 1.0), &[7], 4)).contains("unknown distribution kind 7")
    );
    // With no section the kind is read from the checksum's bytes: the checksum then cannot match.
    let e = err(file(2, 2, 1, &ops, 1, (-1.0, 1.0), &[], 4));
    assert!(
        e.contains("truncated") || e.contains("checksum") || e.contains("distribution kind"),
        "{e}"
    );
    let mut g = vec![1u8];
    g.extend(f32s(&[0.0, f32::NAN]));
    assert!(err(file(2, 2, 1, &ops, 1, (-1.0, 1.0), &g, 4)).contains("finite"));
    let mut g = vec![1u8];
    g.extend(f32s(&[0.0, 0.0]));
    assert!(err(file(2, 2, 1, &ops, 2, (-1.0, 1.0), &g, 4)).contains("clip output mode"));
    // A squashed Gaussian over a network with no final tanh, and a head of the wrong shape.
    let mut sq = vec![2u8];
    sq.extend(1u32.to_le_bytes());
    assert!(err(file(2, 2, 1, &ops, 2, (-1.0, 1.0), &sq, 4)).contains("final tanh"));
    let good = squashed(-20.0, 2.0);
    assert!(Actor::parse(&good).is_ok());
    assert!(err(squashed(1.0, -1.0)).contains("empty range"));
    let mut body = good[..good.len() - 32].to_vec();
    let at = body.len() - 8 - 4 * 8 - 8; // the head's (in, out) sizes
    body[at..at + 4].copy_from_slice(&5u32.to_le_bytes());
    let d = Sha256::digest(&body);
    body.extend(d);
    assert!(err(body).contains("it must map the latent's 3 to 2"));
}
