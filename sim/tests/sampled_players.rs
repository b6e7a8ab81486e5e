//! Sampled players in `piste simulate`: a player that draws its controls from its policy's
//! distribution plays the same matches for the same seed, whatever the batch, and other matches for
//! another seed; its draws do not depend on the other side's mode; its replays re-simulate exactly;
//! and the table counts the distinct matches (final state hashes).

mod common;

use std::path::PathBuf;

use common::simulate_args;
use piste_sim::{SimulateArgs, Verification, simulate};
use sha2::{Digest, Sha256};

/// The version-1 fixture's network as a version-4 file with a Gaussian of std exp(log_std) per control.
fn sampled_actor(log_std: f32) -> PathBuf {
    let v1 = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/checkpoint_v1/sparring_v1.piste-actor");
    let mut bytes = std::fs::read(&v1).unwrap();
    bytes.truncate(bytes.len() - 32);
    bytes[8..12].copy_from_slice(&4u32.to_le_bytes());
    bytes.push(1);
    for _ in 0..10 {
        bytes.extend(log_std.to_le_bytes());
    }
    let sum = Sha256::digest(&bytes);
    bytes.extend(sum);
    let path = std::env::temp_dir().join(format!(
        "piste-sampled-{}-{log_std}.piste-actor",
        std::process::id()
    ));
    std::fs::write(&path, bytes).unwrap();
    path
}

fn args(
    left: &str,
    right: &str,
    seed: u64,
    sample: [bool; 2],
    n_envs: usize,
    threads: usize,
) -> SimulateArgs {
    SimulateArgs {
        seed,
        episodes: 6,
        n_envs,
        threads,
        sample,
        ..simulate_args("foil", left, right)
    }
}

/// The matches' results as `piste simulate --json` prints them.
fn run(a: &SimulateArgs) -> serde_json::Value {
    serde_json::to_value(simulate(a).unwrap()).unwrap()
}

#[test]
fn a_sampled_player_is_reproducible_per_seed_and_differs_across_seeds() {
    let actor = sampled_actor(-0.5);
    let p = actor.to_str().unwrap();
    let det = run(&args(p, "lunge", 3, [false, false], 2, 1));
    // Deterministic players from a fixed start play one match again and again.
    assert_eq!(det["distinct_matches"], 1, "{det}");
    assert_eq!(det["modes"]["left"], "deterministic");
    let a = run(&args(p, "lunge", 3, [true, false], 2, 1));
    assert_eq!(a["modes"]["left"], "sampled");
    assert_eq!(a["distinct_matches"], 6, "every sampled match differs: {a}");
    // Same seed, another batch layout: the same bits.
    let b = run(&args(p, "lunge", 3, [true, false], 4, 2));
    assert_eq!(a["state_hash"], b["state_hash"]);
    assert_eq!(a["final_state_hashes"], b["final_state_hashes"]);
    let c = run(&args(p, "lunge", 4, [true, false], 2, 1));
    assert_ne!(
        a["state_hash"], c["state_hash"],
        "another seed, other matches"
    );
    assert_ne!(a["state_hash"], det["state_hash"]);
}

#[test]
fn one_sides_draws_do_not_depend_on_the_other_sides_mode() {
    let actor = sampled_actor(-1.0);
    let p = actor.to_str().unwrap();
    // Right samples in both runs; left is deterministic in one and sampled in the other. Right's
    // stream is its own, so against a left that plays the same controls the matches are the same:
    // compare right against a built-in left (which plays as always, sampled or not).
    let x = run(&args("lunge", p, 9, [false, true], 3, 1));
    let y = run(&args("lunge", p, 9, [true, true], 3, 1));
    assert_eq!(x["final_state_hashes"], y["final_state_hashes"]);
    assert_eq!(y["modes"]["left"], "deterministic");
    assert!(
        y["mode_notes"][0]
            .as_str()
            .unwrap()
            .contains("built-in opponent"),
        "{y}"
    );
}

#[test]
fn a_sampled_match_replays_exactly() {
    let actor = sampled_actor(-0.5);
    let dir = std::env::temp_dir().join(format!("piste-sampled-replays-{}", std::process::id()));
    let mut a = args(
        actor.to_str().unwrap(),
        actor.to_str().unwrap(),
        21,
        [true, true],
        2,
        2,
    );
    a.record = Some(dir.clone());
    let r = run(&a);
    assert_eq!(r["modes"]["right"], "sampled");
    for k in 0..6 {
        let (v, _) =
            piste_sim::verify_file(&dir.join(format!("match_{k:06}.replay")), None).unwrap();
        assert!(
            matches!(v, Verification::Identical { .. }),
            "match {k}: {v:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_without_a_distribution_plays_deterministically_and_says_why() {
    let v1 = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/checkpoint_v1/sparring_v1.piste-actor");
    let p = v1.to_str().unwrap();
    let det = run(&args(p, "lunge", 3, [false, false], 2, 1));
    let sim = simulate(&args(p, "lunge", 3, [true, false], 2, 1)).unwrap();
    assert!(
        sim.mode_notes[0].contains("holds no action distribution; re-export"),
        "{:?}",
        sim.mode_notes
    );
    let v = serde_json::to_value(&sim).unwrap();
    assert_eq!(v["modes"]["left"], "deterministic");
    assert_eq!(
        v["state_hash"], det["state_hash"],
        "the same matches as deterministic play"
    );
}

#[test]
fn a_players_draws_are_its_own_whatever_the_other_player_does() {
    // Both sides play the same sampled actor; left samples in one run and not in the other. At the
    // first step right sees the same start either way, so its first controls are its own draws: the
    // same in both runs only if right's stream does not depend on left's (a shared stream would hand
    // right other values once left drew first).
    let actor = sampled_actor(-0.5);
    let p = actor.to_str().unwrap();
    let first_controls = |left_samples: bool| {
        let dir = std::env::temp_dir().join(format!(
            "piste-sampled-own-{}-{left_samples}",
            std::process::id()
        ));
        let mut a = args(p, p, 13, [left_samples, true], 2, 1);
        a.record = Some(dir.clone());
        run(&a);
        let r = piste_sim::Replay::load(&dir.join("match_000000.replay")).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        r.row(0).to_vec()
    };
    let (det, sampled) = (first_controls(false), first_controls(true));
    assert_ne!(
        det[..10],
        sampled[..10],
        "left's own controls change with its mode"
    );
    assert_eq!(det[10..], sampled[10..], "right's draws do not");
}
