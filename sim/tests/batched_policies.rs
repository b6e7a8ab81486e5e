//! In-engine policies evaluated per run of envs (checkpoint actors as one matrix product over a
//! thread's share, a policy with per-env state): every env's results depend only on its own seed, not
//! on the number of threads or the batch size, over episodes that end and restart automatically.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Outputs, Player, Policy,
    PolicyState, Rng, built_in_policy, resolve_policy,
};
use rand::Rng as _;
use sha2::{Digest, Sha256};

fn actor_file(version: u32) -> PathBuf {
    let v1 = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/checkpoint_v1/sparring_v1.piste-actor");
    if version == 1 {
        return v1;
    }
    // The same network as a version-2 file (same layout, new version, checksum re-sealed).
    let mut bytes = std::fs::read(&v1).unwrap();
    bytes.truncate(bytes.len() - 32);
    bytes[8..12].copy_from_slice(&version.to_le_bytes());
    let sum = Sha256::digest(&bytes);
    bytes.extend(sum);
    let path = std::env::temp_dir().join(format!(
        "piste-batched-{}-v{version}.piste-actor",
        std::process::id()
    ));
    std::fs::write(&path, bytes).unwrap();
    path
}

/// Holds one random control per episode, drawn at the episode's start from the env's stream (what an
/// options policy does with its current option), and flips its sign on every step.
#[derive(Debug)]
struct Sticky;

impl Policy for Sticky {
    fn name(&self) -> &str {
        "sticky"
    }
    fn act(&self, _: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
    }
    fn state_size(&self) -> usize {
        1
    }
    fn reset(&self, _: &[f32], state: &mut PolicyState) {
        state.slot[0] = state.rng.random_range(-2.0..=2.0);
    }
    fn act_one(&self, _: &[f32], state: &mut PolicyState, out: &mut [f64]) {
        out.fill(state.slot[0]);
        out[1] = 2.0;
        state.slot[0] = -state.slot[0];
    }
}

fn run(left: &Player, right: &Player, n: usize, threads: usize, steps: usize) -> (Vec<u64>, u64) {
    let mut b = Batch::new(
        BatchSpec::new(
            common::spec_with("foil", &[], 0.1),
            [left.clone(), right.clone()],
        )
        .n_envs(n)
        .threads(threads)
        .max_episode_steps(Some(50))
        .auto_reset(true),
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
    b.reset(41, &mut obs).unwrap();
    let mut episodes = 0;
    // Every step's state hash of each env, folded: a difference in any episode shows, not only in the
    // one running at the end.
    let mut digests = vec![0xcbf2_9ce4_8422_2325_u64; n];
    for _ in 0..steps {
        let mut out = Outputs {
            obs: &mut obs,
            rewards: &mut rew,
            terminated: &mut te,
            truncated: &mut tu,
            final_obs: &mut fin,
            terms: &mut tr,
            info: &mut info,
        };
        b.step(&mut actions, &mut out).unwrap();
        episodes += te.iter().zip(&tu).filter(|(a, b)| **a + **b > 0).count() as u64;
        for (d, h) in digests.iter_mut().zip(b.state_hashes()) {
            *d = (*d ^ h).wrapping_mul(0x0100_0000_01b3);
        }
    }
    (digests, episodes)
}

fn check(left: Player, right: Player) {
    let steps = 120;
    let (reference, episodes) = run(&left, &right, 64, 1, steps);
    assert!(episodes >= 64, "episodes ended and restarted: {episodes}");
    for n in [1, 4, 16, 64] {
        for threads in [1, 2] {
            if (n, threads) == (64, 1) {
                continue; // the reference itself
            }
            let (got, _) = run(&left, &right, n, threads, steps);
            assert_eq!(got, reference[..n], "{n} envs on {threads} threads");
        }
    }
}

#[test]
fn checkpoint_actors_of_both_versions_do_not_depend_on_threads_or_batch_size() {
    let random = Player::Policy(built_in_policy("random").unwrap());
    for version in [1, 2] {
        let actor = Player::Policy(resolve_policy(actor_file(version).to_str().unwrap()).unwrap());
        check(actor.clone(), random.clone());
    }
    // The same actor on both sides: two runs per share.
    let actor = Player::Policy(resolve_policy(actor_file(2).to_str().unwrap()).unwrap());
    check(actor.clone(), actor);
}

#[test]
fn a_policy_with_per_env_state_does_not_depend_on_threads_or_batch_size() {
    let sticky = Player::Policy(Arc::new(Sticky));
    check(sticky, Player::Policy(built_in_policy("lunge").unwrap()));
}

#[test]
fn the_two_actor_versions_play_different_bits_of_the_same_network() {
    // A negative control: the hashes above would catch a change of arithmetic.
    let random = Player::Policy(built_in_policy("random").unwrap());
    let v1 = Player::Policy(resolve_policy(actor_file(1).to_str().unwrap()).unwrap());
    let v2 = Player::Policy(resolve_policy(actor_file(2).to_str().unwrap()).unwrap());
    assert_ne!(
        run(&v1, &random, 4, 1, 100).0,
        run(&v2, &random, 4, 1, 100).0
    );
}
