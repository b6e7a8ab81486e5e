//! The bits an actor file plays, pinned: networks with every layer kind, in each format version the
//! reader evaluates (1 in float64, 2 and 4 in float32, 4 sampled from a Gaussian and a squashed
//! Gaussian, 3 the options file in both choices), evaluated one observation at a time and in runs of
//! every length up to 9. The digests were recorded before the evaluators were merged into one generic
//! core: a change to any evaluated bit (an activation's formula, a sum's order, a draw) fails here.

use std::path::PathBuf;

use piste_sim::{
    Actor, ActorPolicy, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, OptionsActor, OptionsPolicy, Policy,
    PolicyState, RngStream, episode_rng, resolve_policy,
};
use rand::Rng as _;
use sha2::{Digest, Sha256};

const MAGIC: &[u8; 8] = b"PISTEACT";

/// A network of `sizes` (in, hidden..., out), each dense layer followed by the activation of `acts`
/// in turn, written as the exporter writes it (format version `version`, `dist` appended from 4 on).
struct Net {
    obs: usize,
    act: usize,
    ops: Vec<u8>,
    n_ops: u32,
}

impl Net {
    fn new(sizes: &[usize], acts: &[(u8, &[f32])], seed: u64) -> Net {
        let mut rng = episode_rng(seed, 0, 0, RngStream::StartNoise);
        let mut n = Net {
            obs: sizes[0],
            act: *sizes.last().unwrap(),
            ops: Vec::new(),
            n_ops: 0,
        };
        for (k, w) in sizes.windows(2).enumerate() {
            n.dense(w[0], w[1], &mut rng);
            if k + 2 < sizes.len() {
                let (tag, params) = acts[k % acts.len()];
                n.op(tag, params);
            }
        }
        n
    }
    fn dense(&mut self, n_in: usize, n_out: usize, rng: &mut piste_sim::Rng) {
        self.ops.push(1);
        self.ops.extend((n_in as u32).to_le_bytes());
        self.ops.extend((n_out as u32).to_le_bytes());
        let scale = 2.0 / (n_in as f32).sqrt();
        for _ in 0..n_in * n_out + n_out {
            self.ops
                .extend((rng.random_range(-1.0f32..1.0) * scale).to_le_bytes());
        }
        self.n_ops += 1;
    }
    fn op(&mut self, tag: u8, params: &[f32]) {
        self.ops.push(tag);
        params.iter().for_each(|p| self.ops.extend(p.to_le_bytes()));
        self.n_ops += 1;
    }
    fn file(&self, version: u32, output: u8, bound: f32, dist: &[u8]) -> Vec<u8> {
        let meta = br#"{"algorithm":"test"}"#;
        let mut v = MAGIC.to_vec();
        v.extend(version.to_le_bytes());
        v.extend((meta.len() as u32).to_le_bytes());
        v.extend(meta);
        v.extend((self.obs as u32).to_le_bytes());
        v.extend((self.act as u32).to_le_bytes());
        v.extend(self.n_ops.to_le_bytes());
        v.extend(&self.ops);
        v.push(output);
        (0..self.act).for_each(|_| v.extend((-bound).to_le_bytes()));
        (0..self.act).for_each(|_| v.extend(bound.to_le_bytes()));
        if version >= 4 {
            v.extend(dist);
        }
        let d = Sha256::digest(&v);
        v.extend(d);
        v
    }
}

/// Every activation, with parameters where it has them.
const ACTS: [(u8, &[f32]); 7] = [
    (2, &[]),
    (3, &[]),
    (4, &[0.07]),
    (5, &[0.8]),
    (6, &[]),
    (7, &[]),
    (8, &[-0.6, 0.9]),
];

fn observations(n: usize, dim: usize, seed: u64) -> Vec<f32> {
    let mut rng = episode_rng(seed, 1, 0, RngStream::StartNoise);
    (0..n * dim)
        .map(|_| rng.random_range(-3.0f32..3.0))
        .collect()
}

fn bits(h: &mut Sha256, v: &[f64]) {
    v.iter().for_each(|x| h.update(x.to_bits().to_le_bytes()));
}

/// Each file's actions, alone and in runs of 1 to 9, into one digest.
fn deterministic_digest() -> String {
    let mut h = Sha256::new();
    let shapes: [&[usize]; 4] = [&[60, 64, 64, 10], &[7, 13, 3], &[1, 1], &[13, 33, 9, 17, 5]];
    for (s, sizes) in shapes.iter().enumerate() {
        for rot in 0..ACTS.len() {
            let acts: Vec<_> = ACTS
                .iter()
                .cycle()
                .skip(rot)
                .take(ACTS.len())
                .copied()
                .collect();
            let net = Net::new(sizes, &acts, (s * 10 + rot) as u64);
            for version in [1, 2, 4] {
                for output in [1, 2] {
                    let a = Actor::parse(&net.file(version, output, 3.0, &[0])).unwrap();
                    let (od, ad) = (a.obs_dim, a.act_dim);
                    let obs = observations(45, od, s as u64);
                    let mut one = vec![0.0; ad];
                    for o in obs.chunks_exact(od) {
                        a.forward(o, &mut one);
                        bits(&mut h, &one);
                    }
                    let mut at = 0;
                    for rows in 1..=9 {
                        let mut out = vec![0.0; rows * ad];
                        a.forward_rows(&obs[at * od..(at + rows) * od], rows, &mut out);
                        bits(&mut h, &out);
                        at += rows;
                    }
                }
            }
        }
    }
    format!("{:x}", h.finalize())
}

fn temp_file(name: &str, bytes: &[u8]) -> PathBuf {
    let path = std::env::temp_dir().join(format!("piste-bits-{}-{name}", std::process::id()));
    std::fs::write(&path, bytes).unwrap();
    path
}

/// A fencer network's sampled controls (Gaussian and squashed), through `resolve` as the engine
/// plays it: each env of a run from its own stream.
fn sampled_digest() -> String {
    let mut h = Sha256::new();
    let net = Net::new(&[FENCING_OBS_SIZE, 48, 40, FENCING_ACTION_SIZE], &ACTS, 77);
    let mut gauss = vec![1u8];
    (0..FENCING_ACTION_SIZE).for_each(|j| gauss.extend((-1.0f32 + 0.1 * j as f32).to_le_bytes()));
    // The squashed Gaussian: the latent is the first two ops (48 wide), then a final tanh.
    let mut sq = Net::new(&[FENCING_OBS_SIZE, 48, 40, FENCING_ACTION_SIZE], &ACTS, 78);
    sq.op(2, &[]);
    let mut squashed = vec![2u8];
    squashed.extend(2u32.to_le_bytes());
    squashed.extend(48u32.to_le_bytes());
    squashed.extend((FENCING_ACTION_SIZE as u32).to_le_bytes());
    let mut rng = episode_rng(79, 0, 0, RngStream::StartNoise);
    (0..48 * FENCING_ACTION_SIZE + FENCING_ACTION_SIZE)
        .for_each(|_| squashed.extend(rng.random_range(-0.3f32..0.3).to_le_bytes()));
    squashed.extend((-3.0f32).to_le_bytes());
    squashed.extend(0.5f32.to_le_bytes());
    let files = [
        temp_file("gauss.piste-actor", &net.file(4, 1, 0.7, &gauss)),
        temp_file("squashed.piste-actor", &sq.file(4, 2, 0.7, &squashed)),
    ];
    let obs = observations(45, FENCING_OBS_SIZE, 5);
    let obs: Vec<[f32; FENCING_OBS_SIZE]> = obs
        .chunks_exact(FENCING_OBS_SIZE)
        .map(|o| o.try_into().unwrap())
        .collect();
    for f in &files {
        let (p, why) = ActorPolicy::load_sampled(f).unwrap();
        assert!(why.is_none() && p.is_sampled(), "{why:?}");
        let mut at = 0;
        for rows in 1..=9 {
            let mut states: Vec<PolicyState> = (0..rows)
                .map(|k| PolicyState {
                    rng: episode_rng(3, k as u64, 0, RngStream::LeftPolicy),
                    slot: vec![],
                })
                .collect();
            for _ in 0..3 {
                let mut out = vec![0.0; rows * FENCING_ACTION_SIZE];
                p.act_batch(obs[at..at + rows].as_flattened(), &mut states, &mut out);
                bits(&mut h, &out);
            }
            at += rows;
        }
        std::fs::remove_file(f).unwrap();
    }
    format!("{:x}", h.finalize())
}

/// An options file of `k` options on the fencer's sizes, every network a version-1 file.
fn options_file(k: usize, choice: u8) -> Vec<u8> {
    let mut v = MAGIC.to_vec();
    v.extend(3u32.to_le_bytes());
    v.extend(2u32.to_le_bytes());
    v.extend(b"{}");
    v.extend((FENCING_OBS_SIZE as u32).to_le_bytes());
    v.extend((FENCING_ACTION_SIZE as u32).to_le_bytes());
    v.extend((k as u32).to_le_bytes());
    v.push(choice);
    let mut nets = vec![
        Net::new(&[FENCING_OBS_SIZE, FENCING_OBS_SIZE], &ACTS, 90).file(1, 1, 5.0, &[]),
        Net::new(&[FENCING_OBS_SIZE, 24, k], &ACTS, 91).file(1, 1, 1e30, &[]),
    ];
    for o in 0..k {
        let mut t = Net::new(&[FENCING_OBS_SIZE, 16, 1], &ACTS[1..], 92 + o as u64);
        t.op(6, &[]);
        nets.push(t.file(1, 1, 1.0, &[]));
    }
    for o in 0..k {
        nets.push(
            Net::new(
                &[FENCING_OBS_SIZE, 32, FENCING_ACTION_SIZE],
                &ACTS[2..],
                100 + o as u64,
            )
            .file(1, 2, 0.7, &[]),
        );
    }
    for n in nets {
        v.extend((n.len() as u32).to_le_bytes());
        v.extend(n);
    }
    let d = Sha256::digest(&v);
    v.extend(d);
    v
}

/// Options files stepped over episodes of 20 steps, the option carried in each env's state.
fn options_digest() -> String {
    let mut h = Sha256::new();
    let obs = observations(40, FENCING_OBS_SIZE, 6);
    for choice in [1, 2] {
        let bytes = options_file(4, choice);
        let a = OptionsActor::parse(&bytes).unwrap();
        let mut rng = episode_rng(11, 0, 0, RngStream::RightPolicy);
        let mut option = None;
        for (t, o) in obs.chunks_exact(FENCING_OBS_SIZE).enumerate() {
            if t % 20 == 0 {
                option = None;
            }
            let mut out = [0.0; FENCING_ACTION_SIZE];
            a.step(o, &mut rng, &mut option, &mut out);
            bits(&mut h, &out);
            h.update(option.unwrap().to_le_bytes());
        }
        for sampled in [false, true] {
            let f = temp_file("options.piste-actor", &bytes);
            let p: std::sync::Arc<dyn Policy> = if sampled {
                std::sync::Arc::new(OptionsPolicy::load_sampled(&f).unwrap())
            } else {
                resolve_policy(f.to_str().unwrap()).unwrap()
            };
            let mut s = PolicyState {
                rng: episode_rng(12, 0, 0, RngStream::LeftPolicy),
                slot: vec![0.0; p.state_size()],
            };
            p.reset(&obs[..FENCING_OBS_SIZE], &mut s);
            for o in obs.chunks_exact(FENCING_OBS_SIZE) {
                let mut out = [0.0; FENCING_ACTION_SIZE];
                p.act_one(o, &mut s, &mut out);
                bits(&mut h, &out);
                bits(&mut h, &s.slot);
            }
            std::fs::remove_file(f).unwrap();
        }
    }
    format!("{:x}", h.finalize())
}

#[test]
fn actor_files_play_the_recorded_bits() {
    assert_eq!(
        deterministic_digest(),
        "923935ab3b8f868ab72ff072961dedc9badf747a33bab806c39b8a59bb462ff6"
    );
}

#[test]
fn sampled_actor_files_play_the_recorded_bits() {
    assert_eq!(
        sampled_digest(),
        "d07e8d018fe0135a76dd7c36ff600c571a1eb77f71d9b34d6ae47b34ccfff9c5"
    );
}

#[test]
fn options_files_play_the_recorded_bits() {
    assert_eq!(
        options_digest(),
        "e0c27e312c52f9452db5ef7f52a6068d7b438af4b8b00fe20dbc4b71e0c66b8d"
    );
}
