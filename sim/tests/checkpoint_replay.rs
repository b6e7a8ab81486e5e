//! Matches recorded against a checkpoint opponent (actor format version 1, evaluated in float64)
//! before in-engine actors were batched: the fixture's replays still verify, and replaying the same
//! seeds against the same actor file, in a batch on one or two threads, takes exactly the recorded
//! controls (the version-1 path keeps its arithmetic).

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use piste_sim::{
    Actor, Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, Outputs,
    Player, Replay, Verification, built_in_policy, resolve_policy, verify_replay,
};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/checkpoint_v1")
        .join(name)
}

fn replays() -> Vec<Replay> {
    (0..2)
        .map(|k| {
            Replay::load(&fixture(&format!("match_{k:06}.replay"))).expect("fixture replay loads")
        })
        .collect()
}

#[test]
fn replays_recorded_against_a_version_1_actor_still_verify() {
    for r in replays() {
        let mut m = Match::new(common::spec_with("foil", &[], r.header.random_init));
        assert!(
            matches!(
                verify_replay(&r, &mut m).unwrap(),
                Verification::Identical { .. }
            ),
            "{:?}",
            r.header
        );
    }
}

#[test]
fn a_version_1_actor_plays_the_recorded_controls_to_the_bit() {
    let path = fixture("sparring_v1.piste-actor");
    assert_eq!(Actor::load(&path).unwrap().version, 1);
    let recorded = replays();
    for threads in [1, 2] {
        let policy = resolve_policy(path.to_str().unwrap()).unwrap();
        let random = built_in_policy("random").unwrap();
        let h = &recorded[0].header;
        let n = recorded.len();
        let mut b = Batch::new(
            BatchSpec::new(
                common::spec_with("foil", &[], h.random_init),
                [Player::Policy(policy), Player::Policy(Arc::clone(&random))],
            )
            .n_envs(n)
            .threads(threads),
        )
        .unwrap();
        let terms = b.n_terms();
        let (mut obs, mut fin) = (
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
        );
        let (mut rew, mut tr) = (vec![0f32; n * 2], vec![0f32; n * 2 * terms]);
        let (mut te, mut tu) = (vec![0u8; n], vec![0u8; n]);
        let mut info = vec![EnvInfo::default(); n];
        let mut actions = vec![0f64; n * 2 * FENCING_ACTION_SIZE];
        b.reset(h.seed, &mut obs).unwrap();
        let mut played: Vec<Vec<f64>> = vec![Vec::new(); n];
        while te.contains(&0) {
            let mut out = Outputs {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tu,
                final_obs: &mut fin,
                terms: &mut tr,
                info: &mut info,
            };
            let before: Vec<u32> = b.matches().map(|m| m.step_count()).collect();
            b.step(&mut actions, &mut out).unwrap();
            for (e, m) in b.matches().enumerate() {
                if m.step_count() > before[e] {
                    let c = m.controls();
                    played[e].extend_from_slice(&c[0]);
                    played[e].extend_from_slice(&c[1]);
                }
            }
        }
        for r in &recorded {
            let got = &played[r.header.env_index as usize];
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(got),
                bits(&r.controls),
                "env {} on {threads} threads",
                r.header.env_index
            );
        }
    }
}
