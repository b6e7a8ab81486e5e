//! A rules seed varies the rule file's draws alone: the physics, the start noise and the built-in
//! players follow the match's seed whatever it is; by default it is the match's seed, so every
//! digest stays; replays carry it.

mod common;

use std::sync::Arc;

use common::{Actions, sport_file};
use piste_rules::RuleSet;
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, MatchSpec, Outputs,
    Player, Recorder, Verification, built_in_policy as built_in, verify_replay,
};

/// Foil whose time limit is drawn at every reset: the episode's length shows the rules' draw.
fn drawn_clock() -> Arc<RuleSet> {
    let text = format!(
        "include \"{}\"\nparam extra_steps = 0\nat start do start clock 20 + random() * 60 // 1\n",
        sport_file("foil")
    );
    Arc::new(RuleSet::from_str(&text, "drawn.rules").unwrap_or_else(|d| panic!("{d}")))
}

fn spec(rules_seed: Option<u64>) -> MatchSpec {
    let rules = drawn_clock();
    let params = rules.default_params();
    MatchSpec::new(rules, params, 0.1)
        .unwrap()
        .with_rules_seed(rules_seed)
}

/// Steps episode 0 under match seed 5 with fixed random controls until it ends: the qpos after
/// every step, the last step and the state hashes.
fn episode(rules_seed: Option<u64>) -> (Vec<Vec<f64>>, u32, Vec<u64>) {
    let mut m = Match::new(spec(rules_seed));
    m.reset_episode(5, 0, 0);
    let mut actions = Actions::new(11);
    let (mut qpos, mut hashes) = (vec![m.arena().data().qpos().to_vec()], vec![m.state_hash()]);
    loop {
        let (l, r) = actions.next();
        let done = m.step(&l, &r).unwrap().terminated();
        qpos.push(m.arena().data().qpos().to_vec());
        hashes.push(m.state_hash());
        if done {
            return (qpos, m.step_count(), hashes);
        }
    }
}

#[test]
fn by_default_the_rules_draw_from_the_match_seed() {
    let (q0, end0, h0) = episode(None);
    let (q1, end1, h1) = episode(Some(5));
    assert_eq!((q0, end0, h0), (q1, end1, h1));
}

#[test]
fn a_rules_seed_changes_the_draws_and_nothing_else() {
    let (q0, _, h0) = episode(None);
    let mut ends = std::collections::BTreeSet::new();
    for r in 0..8 {
        let (q, end, h) = episode(Some(r));
        // The physics (start noise included) is the same step for step, as far as both run.
        let n = q.len().min(q0.len());
        assert_eq!(q[..n], q0[..n], "rules seed {r}");
        if r != 5 {
            assert_ne!(
                h[0], h0[0],
                "the draw stream is part of the state (rules seed {r})"
            );
        }
        // What the rules drew is what `piste rules run --seed R` draws.
        let script = piste_rules::Script::from_json(&drawn_clock(), b"[]").unwrap();
        let run =
            piste_rules::run_script(&drawn_clock(), &drawn_clock().default_params(), &script, r);
        assert_eq!(run.verdict.decided_step, Some(end), "rules seed {r}");
        ends.insert(end);
    }
    assert!(
        ends.len() > 3,
        "the episode's length follows the draws: {ends:?}"
    );
}

#[test]
fn the_built_in_players_and_the_start_noise_keep_the_match_seed() {
    let first_steps = |rules_seed: Option<u64>| {
        let random = || Player::Policy(built_in("random").unwrap());
        let mut b =
            Batch::new(BatchSpec::new(spec(rules_seed), [random(), random()]).n_envs(2)).unwrap();
        let n = b.n_envs();
        let mut obs = vec![0f32; n * 2 * FENCING_OBS_SIZE];
        let mut fin = obs.clone();
        b.reset(3, &mut obs).unwrap();
        let mut seen = vec![obs.clone()];
        let terms = b.n_terms();
        let (mut rew, mut tr) = (vec![0f32; n * 2], vec![0f32; n * 2 * terms]);
        let (mut te, mut tu) = (vec![0u8; n], vec![0u8; n]);
        let mut info = vec![EnvInfo::default(); n];
        let mut actions = vec![0f64; n * 2 * FENCING_ACTION_SIZE];
        // The drawn time limits are at least 20 steps: every env still plays at step 19.
        for _ in 0..19 {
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
            assert_eq!(te, [0, 0]);
            seen.push(obs.clone());
        }
        (seen, b.state_hashes())
    };
    let (obs_a, hash_a) = first_steps(None);
    let (obs_b, hash_b) = first_steps(Some(1234));
    assert_eq!(obs_a, obs_b);
    // A negative control: the hashes do tell the two apart (the draw keys differ).
    assert_ne!(hash_a, hash_b);
}

#[test]
fn a_replay_carries_its_rules_seed() {
    let record = |rules_seed: Option<u64>| {
        let mut m = Match::new(spec(rules_seed));
        m.reset_episode(5, 0, 0);
        let mut rec = Recorder::start(&m, "drawn.rules", 10);
        let mut actions = Actions::new(11);
        loop {
            let (l, r) = actions.next();
            let done = m.step(&l, &r).unwrap().terminated();
            rec.record(&m);
            if done {
                return rec.finish();
            }
        }
    };
    let replay = record(Some(77));
    assert_eq!(replay.header.rules_seed, Some(77));
    // Re-simulated in a match built without one: the replay's rules seed is taken.
    let mut fresh = Match::new(spec(None));
    assert!(matches!(
        verify_replay(&replay, &mut fresh).unwrap(),
        Verification::Identical { .. }
    ));
    // Through the file format, too.
    let loaded = piste_sim::Replay::from_bytes(&replay.to_bytes()).unwrap();
    assert_eq!(loaded, replay);
    // A negative control: another rules seed re-simulates to other draws.
    let mut altered = replay.clone();
    altered.header.rules_seed = Some(78);
    assert!(matches!(
        verify_replay(&altered, &mut Match::new(spec(None))).unwrap(),
        Verification::Differs { .. }
    ));
    // A replay without one writes no such field: its bytes are what they were.
    let plain = record(None);
    assert_eq!(plain.header.rules_seed, None);
    let bytes = plain.to_bytes();
    assert!(!String::from_utf8_lossy(&bytes).contains("rules_seed"));
}
