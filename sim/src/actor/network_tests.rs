//! Tests of the actor file reader and its networks.

use super::*;
use crate::actor::format::{FORMAT_VERSION, MAGIC, MAX_WIDTH};
use crate::layout::FENCER_NJ as NJ;
use crate::observation::FENCING_OBS_SIZE as OBS_SIZE;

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
    Actor::parse(bytes)
        .expect_err("should be refused")
        .to_string()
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
    // The wrong sizes for a fencer are refused when it is asked to play one.
    let small = dir.join("small.piste-actor");
    std::fs::write(
        &small,
        Builder::new(2, 2).dense(2, 2, |_, _| 1.0, |_| 0.0).bytes(),
    )
    .unwrap();
    // It loads (a file does not know its sport) but is refused as a foil player, with both
    // layouts named; a fencer's file fits.
    let foil = crate::model::SportModel::load("foil").unwrap();
    let e = crate::opponent::resolve(small.to_str().unwrap())
        .unwrap()
        .check_fits(&foil)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("2 observations")
            && e.contains("small.piste-actor")
            && e.contains("a foil player has 60 observations and 10 controls"),
        "{e}"
    );
    crate::opponent::resolve(plain.to_str().unwrap())
        .unwrap()
        .check_fits(&foil)
        .unwrap();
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

/// `fencer()`'s network with `record` as its metadata's player record.
fn fencer_with_player(record: &str) -> Vec<u8> {
    let mut b = fencer();
    b.metadata = format!(r#"{{"algorithm":"test","player":{record}}}"#).into_bytes();
    b.bytes()
}

#[test]
fn a_player_record_of_another_model_is_refused_and_a_file_without_one_plays_as_a_fencer() {
    let dir = std::env::temp_dir().join(format!("piste-player-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let foil = crate::model::SportModel::load("foil").unwrap();
    let fits = |name: &str, bytes: Vec<u8>| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        crate::opponent::resolve(path.to_str().unwrap()).and_then(|p| p.check_fits(&foil))
    };
    // The fencer's own record, as the exporter writes it, fits every fencing sport.
    let fencer_model = crate::model::PlayerModel::fencer();
    assert_eq!(foil.player, fencer_model);
    let own = format!(
        r#"{{"model":"fencer","model_sha256":"{}","obs_size":60,"action_size":10}}"#,
        fencer_model.sha256
    );
    fits("own.piste-actor", fencer_with_player(&own)).unwrap();
    for sport in ["epee", "sabre"] {
        let model = crate::model::SportModel::load(sport).unwrap();
        let path = dir.join("own.piste-actor");
        let p = crate::opponent::resolve(path.to_str().unwrap()).unwrap();
        p.check_fits(&model).unwrap();
    }
    // A file written before the record existed plays as a fencer's.
    fits("old.piste-actor", fencer().bytes()).unwrap();
    // Another model's player, of the fencer's sizes, is refused naming both models.
    let ant = r#"{"model":"ant","model_sha256":"ab12","obs_size":60,"action_size":10}"#;
    let e = fits("ant.piste-actor", fencer_with_player(ant))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ant.piste-actor")
            && e.contains("its player was trained on the `ant` model (sha256 ab12)")
            && e.contains(&format!(
                "a foil player is the `fencer` model (sha256 {})",
                fencer_model.sha256
            )),
        "{e}"
    );
    // The fencer's name with other bodies (another sha256) is another model too.
    let changed = r#"{"model":"fencer","model_sha256":"00","obs_size":60,"action_size":10}"#;
    let e = fits("changed.piste-actor", fencer_with_player(changed))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`fencer` model (sha256 00)"), "{e}");
    // A record that disagrees with its own network, or lacks a field, is refused when loaded.
    let sizes = r#"{"model":"fencer","model_sha256":"00","obs_size":61,"action_size":10}"#;
    let e = fits("sizes.piste-actor", fencer_with_player(sizes))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("says 61 observations and 10 controls; the network maps 60 to 10"),
        "{e}"
    );
    let e = fits(
        "bare.piste-actor",
        fencer_with_player(r#"{"model":"fencer"}"#),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("player record has no text `model_sha256`"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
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

/// A refusal is a value with its facts (which field, where, what was found), and its sentence is
/// the one users read.
#[test]
fn refusals_carry_the_field_and_the_offset() {
    let e = Actor::parse(b"PISTEACT").unwrap_err();
    assert!(
        matches!(&e, crate::ActorFormatError::Truncated { field, len: 8, n: 4, at: 8 }
            if field == "the format version"),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "truncated: the file ends at byte 8 while reading the format version (4 bytes from byte 8)"
    );
    let mut b = b"PISTEACT".to_vec();
    b.extend(3u32.to_le_bytes());
    let e = Actor::parse(&b).unwrap_err();
    assert!(
        matches!(e, crate::ActorFormatError::Version { version: 3 }),
        "{e:?}"
    );
}

#[test]
fn a_fencer_s_file_is_refused_on_a_fencing_model_of_other_control_ranges() {
    // The fencer's record covers its bodies and motors, not the arena's ranges for them: a variant
    // whose motors take [-1, 1] has the same record, and a fencer trained in [-2, 2] is refused.
    let xml = crate::model::mjcf("foil").unwrap();
    let narrow = xml.replace(r#"ctrlrange="-2 2""#, r#"ctrlrange="-1 1""#);
    assert_ne!(narrow, xml);
    let variant = crate::model::SportModel::from_xml("foil", narrow).unwrap();
    assert_eq!(variant.player, crate::model::PlayerModel::fencer());
    assert_eq!(variant.action_bounds()[0], [-1.0, 1.0]);
    let dir = std::env::temp_dir().join(format!("piste-range-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let own = format!(
        r#"{{"model":"fencer","model_sha256":"{}","obs_size":60,"action_size":10}}"#,
        crate::model::PlayerModel::fencer().sha256
    );
    for (name, bytes) in [
        ("recorded.piste-actor", fencer_with_player(&own)),
        ("unrecorded.piste-actor", fencer().bytes()),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        let p = crate::opponent::resolve(path.to_str().unwrap()).unwrap();
        p.check_fits(&crate::model::SportModel::load("foil").unwrap())
            .unwrap();
        let e = p.check_fits(&variant).unwrap_err().to_string();
        assert!(
            e.contains("trained with every control in [-2, 2]; this foil model's control ranges are [[-1.0, 1.0]"),
            "{name}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
