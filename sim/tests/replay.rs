//! Replays re-simulate to the bit; truncated, altered or foreign files give clear errors.

mod common;

use common::{Actions, spec_with, sport_file};
use piste_sim::{FENCING_ACTION_SIZE, Match, Recorder, Replay, Verification, verify_replay};

fn recorded(steps: usize) -> (Replay, Match) {
    let mut m = Match::new(spec_with("foil", &[("w_energy", 0.05)], 0.1));
    m.reset_episode(3, 2, 1);
    let mut rec = Recorder::start(&m, &sport_file("foil"), 10);
    let mut actions = Actions::new(5);
    for _ in 0..steps {
        let (l, r) = actions.next();
        let done = m.step(&l, &r).unwrap().terminated();
        rec.record(&m);
        if done {
            break;
        }
    }
    (rec.finish(), m)
}

#[test]
fn a_replay_re_simulates_identically_through_a_file() {
    let (replay, m) = recorded(120);
    let dir = tempdir();
    let path = dir.join("a.replay");
    replay.save(&path).unwrap();
    let loaded = Replay::load(&path).unwrap();
    assert_eq!(loaded, replay);
    let mut fresh = piste_sim::match_for(&loaded, None, &path).unwrap();
    assert_eq!(
        verify_replay(&loaded, &mut fresh).unwrap(),
        Verification::Identical {
            steps: replay.steps()
        }
    );
    assert_eq!(fresh.state_hash(), m.state_hash());
    let (v, _) = piste_sim::verify_file(&path, None).unwrap();
    assert!(matches!(v, Verification::Identical { .. }), "{v:?}");
}

#[test]
fn a_changed_action_is_reported_at_the_first_differing_step() {
    let (mut replay, _) = recorded(120);
    replay.controls[42 * 2 * FENCING_ACTION_SIZE + 3] += 0.25;
    let path = tempdir().join("changed.replay");
    replay.save(&path).unwrap();
    let (v, _) = piste_sim::verify_file(&path, None).unwrap();
    // Hashes are stored every 10 steps: the change at step 43 shows at step 50.
    assert!(matches!(v, Verification::Differs { step: 50, .. }), "{v:?}");
}

#[test]
fn a_changed_parameter_is_caught() {
    let (mut replay, _) = recorded(60);
    for (name, value) in replay.header.params.iter_mut() {
        if name == "w_energy" {
            *value = 0.02;
        }
    }
    let path = tempdir().join("param.replay");
    replay.save(&path).unwrap();
    let (v, _) = piste_sim::verify_file(&path, None).unwrap();
    assert!(matches!(v, Verification::Differs { .. }), "{v:?}");
}

#[test]
fn truncated_altered_and_foreign_files_are_refused_clearly() {
    let (replay, _) = recorded(50);
    let bytes = replay.to_bytes();
    let dir = tempdir();
    for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        let err = Replay::from_bytes(&bytes[..cut]).unwrap_err().to_string();
        assert!(
            err.contains("truncated")
                || err.contains("not a piste replay")
                || err.contains("checksum"),
            "cut at {cut}: {err}"
        );
    }
    let mut altered = bytes.clone();
    let at = altered.len() - 100;
    altered[at] ^= 0x40;
    assert!(
        Replay::from_bytes(&altered)
            .unwrap_err()
            .to_string()
            .contains("checksum")
    );
    let mut huge = bytes.clone();
    // A step count claiming more than the file holds is refused before anything is allocated.
    let header_len = u32::from_le_bytes(huge[12..16].try_into().unwrap()) as usize;
    huge[16 + header_len..20 + header_len].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(
        Replay::from_bytes(&huge)
            .unwrap_err()
            .to_string()
            .contains("exceeds the limit")
    );
    let foreign = dir.join("foreign.replay");
    std::fs::write(&foreign, b"GIF89a not a replay at all").unwrap();
    let e = piste_sim::verify_file(&foreign, None).unwrap_err();
    assert!(e.to_string().contains("not a piste replay"), "{e}");
    let e = piste_sim::verify_file(&dir.join("missing.replay"), None).unwrap_err();
    assert!(e.to_string().contains("missing.replay"), "{e}");
}

#[test]
fn a_replay_of_other_rules_is_refused() {
    let (replay, _) = recorded(30);
    let path = tempdir().join("r.replay");
    replay.save(&path).unwrap();
    let e =
        piste_sim::verify_file(&path, Some(std::path::Path::new(&sport_file("epee")))).unwrap_err();
    assert!(
        matches!(&e, piste_sim::ReplayMatchError::RulesHash { .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("hash"), "{e}");
}

#[test]
fn simulate_records_replays_that_verify() {
    let dir = tempdir();
    let args = piste_sim::SimulateArgs {
        rules: sport_file("foil").into(),
        seed: 4,
        episodes: 3,
        n_envs: 2,
        threads: 2,
        left: "lunge".into(),
        right: "random".into(),
        sets: vec![],
        record: Some(dir.clone()),
        record_count: None,
        random_init: 0.1,
        sample: [false, false],
        drift: None,
        episode_cap: None,
        rules_seed: None,
    };
    piste_sim::simulate(&args).unwrap();
    for k in 0..3 {
        let (v, _) =
            piste_sim::verify_file(&dir.join(format!("match_{k:06}.replay")), None).unwrap();
        assert!(
            matches!(v, Verification::Identical { .. }),
            "match {k}: {v:?}"
        );
    }
    let _ = FENCING_ACTION_SIZE;
}

fn record_args(
    dir: &std::path::Path,
    episodes: u64,
    n_envs: usize,
    threads: usize,
    record_count: Option<u64>,
) -> piste_sim::SimulateArgs {
    piste_sim::SimulateArgs {
        rules: sport_file("foil").into(),
        seed: 11,
        episodes,
        n_envs,
        threads,
        left: "lunge".into(),
        right: "random".into(),
        sets: vec![],
        record: Some(dir.to_path_buf()),
        record_count,
        random_init: 0.1,
        sample: [false, false],
        drift: None,
        episode_cap: None,
        rules_seed: None,
    }
}

fn files(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn simulate_record_count_keeps_only_the_first_matches() {
    let dir = tempdir();
    let sim = piste_sim::simulate(&record_args(&dir, 5, 2, 2, Some(2))).unwrap();
    assert_eq!(files(&dir), ["match_000000.replay", "match_000001.replay"]);
    for k in 0..2 {
        let (v, _) =
            piste_sim::verify_file(&dir.join(format!("match_{k:06}.replay")), None).unwrap();
        assert!(
            matches!(v, Verification::Identical { .. }),
            "match {k}: {v:?}"
        );
    }
    // The JSON lists the recorded matches, in order, with how each ended.
    let json = serde_json::to_value(&sim).unwrap();
    let recorded = json["recorded"].as_array().unwrap();
    assert_eq!(recorded.len(), 2);
    for (k, r) in recorded.iter().enumerate() {
        assert_eq!(r["match"], k as u64);
        assert_eq!(r["file"], format!("match_{k:06}.replay"));
        assert!(r["length"].as_u64().unwrap() > 0);
        assert!(
            json["counts"][r["category"].as_str().unwrap()]
                .as_u64()
                .unwrap()
                >= 1
        );
    }
    assert_eq!(
        json["counts"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum::<u64>(),
        5
    );
}

#[test]
fn simulate_records_the_same_matches_with_any_envs_or_threads() {
    let (one, many) = (tempdir(), tempdir());
    piste_sim::simulate(&record_args(&one, 5, 1, 1, Some(3))).unwrap();
    piste_sim::simulate(&record_args(&many, 5, 4, 3, Some(3))).unwrap();
    assert_eq!(files(&one), files(&many));
    for name in files(&one) {
        assert_eq!(
            std::fs::read(one.join(&name)).unwrap(),
            std::fs::read(many.join(&name)).unwrap(),
            "{name}"
        );
    }
}

#[test]
fn simulate_refuses_a_record_count_of_zero_or_without_a_folder() {
    let dir = tempdir();
    let e = piste_sim::simulate(&record_args(&dir, 3, 1, 1, Some(0))).unwrap_err();
    assert!(
        matches!(e, piste_sim::SimulateError::NoRecordCount),
        "{e:?}"
    );
    assert_eq!(e.to_string(), "--record-count must be at least 1");
    assert!(files(&dir).is_empty());
    let mut args = record_args(&dir, 3, 1, 1, Some(2));
    args.record = None;
    let e = piste_sim::simulate(&args).unwrap_err();
    assert_eq!(e.to_string(), "--record-count needs --record DIR");
}

fn tempdir() -> std::path::PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let d = std::env::temp_dir().join(format!(
        "piste-replay-test-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}
