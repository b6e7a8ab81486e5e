//! Determinism: the same seed, rules and actions give the same bits, in one run or two, with one
//! thread or two, in batches of 1 or 16; snapshots restore bit for bit; negative controls diverge.

mod common;

use common::{Actions, spec, spec_with};
use piste_rules::Agent;
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, Outputs, Player,
};

/// Plays `steps` steps of random actions (resetting finished episodes) and returns the final hash.
fn play(m: &mut Match, actions: &mut Actions, steps: usize) -> u64 {
    for _ in 0..steps {
        let (l, r) = actions.next();
        if m.step(&l, &r).unwrap().terminated() {
            m.reset_next();
        }
    }
    m.state_hash()
}

#[test]
fn same_seed_and_actions_give_the_same_hash_after_1000_steps() {
    let run = || {
        let mut m = Match::new(spec_with("foil", &[], 0.1));
        m.reset_episode(42, 0, 0);
        play(&mut m, &mut Actions::new(7), 1000)
    };
    assert_eq!(run(), run());
}

#[test]
fn different_seeds_give_different_hashes() {
    let mut a = Match::new(spec_with("foil", &[], 0.1));
    let mut b = Match::new(spec_with("foil", &[], 0.1));
    a.reset_episode(1, 0, 0);
    b.reset_episode(2, 0, 0);
    assert_ne!(
        a.state_hash(),
        b.state_hash(),
        "start noise must depend on the seed"
    );
    assert_ne!(
        play(&mut a, &mut Actions::new(7), 100),
        play(&mut b, &mut Actions::new(7), 100)
    );
}

#[test]
fn reset_after_steps_equals_a_fresh_reset() {
    let mut used = Match::new(spec_with("foil", &[], 0.1));
    used.reset_episode(5, 3, 2);
    play(&mut used, &mut Actions::new(1), 137);
    used.reset_episode(5, 3, 2);
    let mut fresh = Match::new(spec_with("foil", &[], 0.1));
    fresh.reset_episode(5, 3, 2);
    assert_eq!(used.state_hash(), fresh.state_hash());
    assert_eq!(
        used.observation(Agent::Left),
        fresh.observation(Agent::Left)
    );
    // And they continue alike: nothing of the earlier episode leaks into the new one.
    assert_eq!(
        play(&mut used, &mut Actions::new(9), 200),
        play(&mut fresh, &mut Actions::new(9), 200)
    );
}

#[test]
fn start_noise_does_not_accumulate_across_resets() {
    let mut m = Match::new(spec_with("foil", &[], 0.1));
    m.reset_episode(5, 0, 0);
    let first = m.observation(Agent::Left).to_vec();
    for _ in 0..5 {
        m.reset_episode(5, 0, 0);
    }
    assert_eq!(&first, m.observation(Agent::Left));
    assert!(
        first[..FENCING_ACTION_SIZE]
            .iter()
            .all(|q| q.abs() <= 0.1 + 1e-6),
        "noise stays within U(-0.1, 0.1): {:?}",
        &first[..FENCING_ACTION_SIZE]
    );
}

#[test]
fn snapshot_and_restore_continue_bit_identically() {
    let mut m = Match::new(spec_with("foil", &[], 0.1));
    m.reset_episode(11, 0, 0);
    play(&mut m, &mut Actions::new(3), 40);
    let snap = m.snapshot();
    let reference = play(&mut m, &mut Actions::new(4), 300);
    m.restore(&snap);
    assert_eq!(play(&mut m, &mut Actions::new(4), 300), reference);
}

/// The controls of the reference's contact-rich "duel" trajectory (the physics oracle's fixture).
fn duel_actions() -> Vec<Vec<f64>> {
    let v: serde_json::Value =
        serde_json::from_str(include_str!("fixtures/reference_trajectories.json")).unwrap();
    let case = v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["kind"] == "duel")
        .expect("a duel case")
        .clone();
    case["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn restoring_is_exact_and_dropping_the_warm_start_diverges() {
    // At every step of a contact-rich match: a restored copy takes the next step exactly as the
    // original does, while a copy without the solver's warm start (the negative control) must differ
    // at some steps: the warm start is part of the state.
    let actions = duel_actions();
    let mut m = Match::new(spec("foil"));
    let mut cold_differs = 0;
    for t in 0..actions.len() - 1 {
        let a = &actions[t];
        if m.step(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..])
            .unwrap()
            .terminated()
        {
            break;
        }
        let snap = m.snapshot();
        let (mut warm, mut cold) = (Match::new(spec("foil")), Match::new(spec("foil")));
        warm.restore(&snap);
        cold.restore(&snap);
        cold.clear_warm_start();
        assert_eq!(warm.state_hash(), m.state_hash());
        let b = &actions[t + 1];
        let mut original = Match::new(spec("foil"));
        original.restore(&snap);
        original
            .step(&b[..FENCING_ACTION_SIZE], &b[FENCING_ACTION_SIZE..])
            .unwrap();
        warm.step(&b[..FENCING_ACTION_SIZE], &b[FENCING_ACTION_SIZE..])
            .unwrap();
        cold.step(&b[..FENCING_ACTION_SIZE], &b[FENCING_ACTION_SIZE..])
            .unwrap();
        assert_eq!(
            warm.state_hash(),
            original.state_hash(),
            "restored copy differs after step {}",
            t + 2
        );
        if cold.state_hash() != original.state_hash() {
            cold_differs += 1;
        }
    }
    assert!(
        cold_differs > 0,
        "dropping the warm start never changed a step: the hash would not catch it"
    );
}

#[test]
fn changing_one_parameter_diverges() {
    // A shorter time limit ends the episode earlier: the same actions lead to other states.
    let mut a = Match::new(spec("foil"));
    let mut b = Match::new(spec_with("foil", &[("time_limit", 50.0)], 0.0));
    assert_ne!(
        play(&mut a, &mut Actions::new(2), 120),
        play(&mut b, &mut Actions::new(2), 120)
    );
    // And a parameter that changes no state still changes the digest: it is part of the match.
    let mut c = Match::new(spec_with("foil", &[("w_energy", 0.03)], 0.0));
    let mut d = Match::new(spec("foil"));
    assert_ne!(c.state_hash(), d.state_hash());
    assert_ne!(
        play(&mut c, &mut Actions::new(2), 10),
        play(&mut d, &mut Actions::new(2), 10)
    );
}

fn batch_hashes(n_envs: usize, threads: usize, steps: usize) -> Vec<u64> {
    run_batch(build_batch(n_envs, threads), steps)
}

fn build_batch(n_envs: usize, threads: usize) -> Batch {
    Batch::new(
        BatchSpec::new(
            spec_with("foil", &[], 0.1),
            [Player::External, Player::External],
        )
        .n_envs(n_envs)
        .threads(threads)
        .auto_reset(true),
    )
    .unwrap()
}

fn run_batch(mut b: Batch, steps: usize) -> Vec<u64> {
    let n_envs = b.n_envs();
    let terms = b.n_terms();
    let (mut obs, mut fin) = (
        vec![0f32; n_envs * 2 * FENCING_OBS_SIZE],
        vec![0f32; n_envs * 2 * FENCING_OBS_SIZE],
    );
    let (mut rew, mut tr) = (vec![0f32; n_envs * 2], vec![0f32; n_envs * 2 * terms]);
    let (mut te, mut tu) = (vec![0u8; n_envs], vec![0u8; n_envs]);
    let mut info = vec![EnvInfo::default(); n_envs];
    b.reset(99, &mut obs).unwrap();
    // Env i's actions come from its own stream, so env 0 sees the same actions in every batch size.
    let mut streams: Vec<Actions> = (0..n_envs as u64).map(|i| Actions::new(1000 + i)).collect();
    let mut actions = vec![0f64; n_envs * 2 * FENCING_ACTION_SIZE];
    for _ in 0..steps {
        for (i, s) in streams.iter_mut().enumerate() {
            let (l, r) = s.next();
            actions[i * 2 * FENCING_ACTION_SIZE..i * 2 * FENCING_ACTION_SIZE + FENCING_ACTION_SIZE]
                .copy_from_slice(&l);
            actions[i * 2 * FENCING_ACTION_SIZE + FENCING_ACTION_SIZE
                ..(i + 1) * 2 * FENCING_ACTION_SIZE]
                .copy_from_slice(&r);
        }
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
    }
    b.state_hashes()
}

#[test]
fn batch_results_do_not_depend_on_threads_or_batch_size() {
    let one_thread = batch_hashes(16, 1, 1000);
    let two_threads = batch_hashes(16, 2, 1000);
    assert_eq!(one_thread, two_threads);
    let single = batch_hashes(1, 1, 1000);
    assert_eq!(
        single[0], one_thread[0],
        "env 0 alone equals env 0 of a batch of 16"
    );
    // And a batch env equals a plain match driven with the same seed and actions.
    let mut m = Match::new(spec_with("foil", &[], 0.1));
    m.reset_episode(99, 0, 0);
    assert_eq!(play(&mut m, &mut Actions::new(1000), 1000), single[0]);
}

#[test]
fn batch_results_do_not_depend_on_which_thread_steps_it() {
    // The thread that builds a batch works in its pool; a batch built on a thread already working in
    // a pool of another size, or stepped from another thread, runs on a plain pool. All give the same
    // bits as one thread.
    let one_thread = batch_hashes(16, 1, 300);
    let joined = std::thread::spawn(|| batch_hashes(16, 2, 300))
        .join()
        .unwrap();
    let beside_another_pool = std::thread::spawn(|| {
        let _three = build_batch(2, 3);
        batch_hashes(16, 2, 300)
    })
    .join()
    .unwrap();
    let built = build_batch(16, 2);
    let elsewhere = std::thread::spawn(move || run_batch(built, 300))
        .join()
        .unwrap();
    assert_eq!(joined, one_thread);
    assert_eq!(beside_another_pool, one_thread);
    assert_eq!(elsewhere, one_thread);
}

/// A golden digest: seed 1, 200 steps of seeded random actions on foil with start noise 0.1. It changes
/// only when the physics, the rules or the hash change; update it deliberately, never to make CI green.
#[test]
fn golden_state_hash() {
    let mut m = Match::new(spec_with("foil", &[], 0.1));
    m.reset_episode(1, 0, 0);
    let got = play(&mut m, &mut Actions::new(1), 200);
    let golden = 0xddf3_c176_cb0c_3f8c_u64;
    assert_eq!(got, golden, "golden digest changed: {got:#018x}");
}

#[test]
fn a_batch_of_rules_without_shaped_terms_steps_every_env() {
    // No reward terms means an empty terms buffer; every env must still be stepped.
    let text: String = std::fs::read_to_string(common::sport_file("foil"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("bonus") && !l.starts_with("penalty"))
        .map(|l| format!("{l}\n"))
        .collect();
    let rules = std::sync::Arc::new(
        piste_rules::RuleSet::from_str(&text, "no_terms.rules").unwrap_or_else(|d| panic!("{d}")),
    );
    assert!(rules.reward_terms().is_empty());
    let params = rules.default_params();
    let spec = piste_sim::MatchSpec::new(rules, params, 0.0).unwrap();
    for threads in [1, 2] {
        let n = 4;
        let mut b = Batch::new(
            BatchSpec::new(spec.clone(), [Player::External, Player::External])
                .n_envs(n)
                .threads(threads)
                .auto_reset(true),
        )
        .unwrap();
        let (mut obs, mut fin) = (
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
        );
        let (mut rew, mut tr) = (vec![0f32; n * 2], Vec::<f32>::new());
        let (mut te, mut tu) = (vec![0u8; n], vec![0u8; n]);
        let mut info = vec![EnvInfo::default(); n];
        let mut actions = vec![0.5f64; n * 2 * FENCING_ACTION_SIZE];
        for _ in 0..3 {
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
        }
        assert!(
            b.matches().all(|m| m.step_count() == 3),
            "threads {threads}"
        );
    }
}
