use sha2::{Digest, Sha256};

use super::*;
use crate::actor::format::{MAGIC, is_options_file};

/// A version-1 actor file: one dense layer (weights row-major), optional extra ops, an output mode.
fn v1(n_in: usize, w: &[f32], b: &[f32], extra: &[u8], output: u8, low: f32, high: f32) -> Vec<u8> {
    let n_out = b.len();
    let mut v = MAGIC.to_vec();
    v.extend(1u32.to_le_bytes());
    v.extend(2u32.to_le_bytes());
    v.extend(b"{}");
    v.extend((n_in as u32).to_le_bytes());
    v.extend((n_out as u32).to_le_bytes());
    v.extend((1 + extra.len() as u32).to_le_bytes());
    v.push(1);
    v.extend((n_in as u32).to_le_bytes());
    v.extend((n_out as u32).to_le_bytes());
    w.iter().chain(b).for_each(|x| v.extend(x.to_le_bytes()));
    v.extend(extra);
    v.push(output);
    (0..n_out).for_each(|_| v.extend(low.to_le_bytes()));
    (0..n_out).for_each(|_| v.extend(high.to_le_bytes()));
    let d = Sha256::digest(&v);
    v.extend(d);
    v
}

/// Two options on a 2-value observation: the master prefers option 0 where x0 > 0; option 0's
/// termination is sigmoid(t x1), option 1's sigmoid(-t x1); option 0 plays 0.5, option 1 plays -0.5.
fn file(choice: u8, t: f32) -> Vec<u8> {
    let mut v = MAGIC.to_vec();
    v.extend(FORMAT_VERSION.to_le_bytes());
    v.extend(2u32.to_le_bytes());
    v.extend(b"{}");
    v.extend(2u32.to_le_bytes());
    v.extend(1u32.to_le_bytes());
    v.extend(2u32.to_le_bytes());
    v.push(choice);
    let nets = [
        v1(2, &[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0], &[], 1, -10.0, 10.0),
        v1(2, &[1.0, 0.0, -1.0, 0.0], &[0.0, 0.0], &[], 1, -1e30, 1e30),
        v1(2, &[0.0, t], &[0.0], &[6], 1, 0.0, 1.0),
        v1(2, &[0.0, -t], &[0.0], &[6], 1, 0.0, 1.0),
        v1(2, &[0.0, 0.0], &[0.5], &[], 1, -2.0, 2.0),
        v1(2, &[0.0, 0.0], &[-0.5], &[], 1, -2.0, 2.0),
    ];
    for n in nets {
        v.extend((n.len() as u32).to_le_bytes());
        v.extend(n);
    }
    let d = Sha256::digest(&v);
    v.extend(d);
    v
}

fn rng() -> Rng {
    crate::rng::episode_rng(7, 0, 0, crate::rng::Stream::RightPolicy)
}

fn run(a: &OptionsActor, obs: [f32; 2], state: &mut Option<u32>, r: &mut Rng) -> f64 {
    let mut out = [0.0];
    a.step(&obs, r, state, &mut out);
    out[0]
}

#[test]
fn the_option_is_kept_until_it_terminates_and_drawn_afresh_at_an_episode_start() {
    let a = OptionsActor::parse(&file(1, 20.0)).unwrap();
    let (mut s, mut r) = (None, rng());
    // Episode start: the master's choice (x0 > 0: option 0).
    assert_eq!(run(&a, [1.0, 0.0], &mut s, &mut r), 0.5);
    assert_eq!(s, Some(0));
    // The master now prefers option 1, but option 0's beta = sigmoid(-20) ~ 0: it carries on.
    assert_eq!(run(&a, [-1.0, -1.0], &mut s, &mut r), 0.5);
    assert_eq!(s, Some(0));
    // beta = sigmoid(20) ~ 1 >= 0.5: it terminates and the master picks option 1.
    assert_eq!(run(&a, [-1.0, 1.0], &mut s, &mut r), -0.5);
    assert_eq!(s, Some(1));
    // Option 1 terminates where x1 < 0 (beta = sigmoid(20)); the master picks option 0 again.
    assert_eq!(run(&a, [1.0, 1.0], &mut s, &mut r), -0.5);
    assert_eq!(run(&a, [1.0, -1.0], &mut s, &mut r), 0.5);
    // A cleared state (the engine's episode start) takes the master's choice whatever came before.
    let mut s = Some(1);
    assert_eq!(run(&a, [1.0, 1.0], &mut s, &mut r), -0.5);
    s = None;
    assert_eq!(run(&a, [1.0, 1.0], &mut s, &mut r), 0.5);
}

#[test]
fn sampled_choices_follow_beta_and_the_master_and_repeat_with_the_seed() {
    // beta_0 at x1 = 1 is sigmoid(ln 1/3) = 0.25; the master at x0 = ln 3 / 2 gives option 0 p = 0.75.
    let t = (1.0f32 / 3.0).ln();
    let a = OptionsActor::parse(&file(2, t)).unwrap();
    let x0 = 3.0f32.ln() / 2.0;
    let (mut r, n) = (rng(), 20_000);
    let (mut starts0, mut switched) = (0, 0);
    for _ in 0..n {
        let mut s = None;
        if run(&a, [x0, 1.0], &mut s, &mut r) == 0.5 {
            starts0 += 1;
        }
        let mut s = Some(0);
        // Terminated options are redrawn from the master (option 1 with p = 0.25): switches = 0.25 x 0.25.
        if run(&a, [x0, 1.0], &mut s, &mut r) == -0.5 {
            switched += 1;
        }
    }
    let p0 = starts0 as f64 / n as f64;
    let sw = switched as f64 / n as f64;
    assert!((p0 - 0.75).abs() < 0.015, "master draws option 0 with {p0}");
    assert!((sw - 0.0625).abs() < 0.01, "switch rate {sw}");
    // The same stream gives the same choices.
    let seq = |mut r: Rng| {
        (0..50)
            .map(|_| run(&a, [x0, 1.0], &mut None, &mut r))
            .collect::<Vec<_>>()
    };
    assert_eq!(seq(rng()), seq(rng()));
}

#[test]
fn a_deterministic_file_played_sampled_draws_its_options() {
    let t = (1.0f32 / 3.0).ln();
    let det = OptionsActor::parse(&file(1, t)).unwrap();
    let sampled = det.clone().sampled();
    assert_eq!(
        (det.choice, sampled.choice),
        (Choice::Deterministic, Choice::Sampled)
    );
    let x0 = 3.0f32.ln() / 2.0;
    let share0 = |a: &OptionsActor| {
        let mut r = rng();
        (0..4000)
            .filter(|_| run(a, [x0, 1.0], &mut None, &mut r) == 0.5)
            .count() as f64
            / 4000.0
    };
    // argmax always picks option 0; draws pick it with p = 0.75.
    assert_eq!(share0(&det), 1.0);
    assert!(
        (share0(&sampled) - 0.75).abs() < 0.03,
        "{}",
        share0(&sampled)
    );
}

#[test]
fn damaged_and_foreign_files_are_refused_with_a_reason() {
    let bytes = file(1, 1.0);
    assert!(OptionsActor::parse(&bytes).is_ok());
    for n in 0..bytes.len() {
        let e = OptionsActor::parse(&bytes[..n]).unwrap_err().to_string();
        assert!(
            e.contains("truncated")
                || e.contains("checksum")
                || e.contains("not a piste actor file"),
            "at {n}: {e}"
        );
    }
    for i in (0..bytes.len()).step_by(7) {
        let mut b = bytes.clone();
        b[i] ^= 0x10;
        assert!(
            OptionsActor::parse(&b).is_err(),
            "byte {i} flipped was accepted"
        );
    }
    let one = v1(2, &[1.0, 0.0], &[0.0], &[], 1, -1.0, 1.0);
    assert!(
        OptionsActor::parse(&one)
            .unwrap_err()
            .to_string()
            .contains("format version 1")
    );
    assert!(
        Actor::parse(&one).is_ok(),
        "version-1 files still parse as plain actors"
    );
}

#[test]
fn an_options_file_resolves_as_an_opponent_by_its_version_and_must_fit_a_fencer() {
    let dir = std::env::temp_dir().join(format!("piste-options-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let small = dir.join("small.piste-actor");
    std::fs::write(&small, file(1, 1.0)).unwrap();
    assert!(is_options_file(&small));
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
    let plain = dir.join("plain.piste-actor");
    std::fs::write(&plain, v1(2, &[1.0, 0.0], &[0.0], &[], 1, -1.0, 1.0)).unwrap();
    assert!(!is_options_file(&plain));
    std::fs::remove_dir_all(&dir).unwrap();
}
