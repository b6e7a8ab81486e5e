//! The shipped variants built on per-fencer variables and draws play in the engine: foil_cards
//! scores a bout through its on-guard resets, and its overtime's coin follows the match's seed,
//! the same on a replay of the same seed and episode.

mod common;

use common::{spec, spec_with};
use piste_rules::{Agent, Script};
use piste_sim::{FENCING_ACTION_SIZE, Match, built_in_policy};

#[test]
fn foil_cards_scores_a_bout_in_simulation() {
    let mut m = Match::new(spec("foil_cards"));
    let mut rng = piste_sim::episode_rng(0, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut a = [0.0; FENCING_ACTION_SIZE];
    for _ in 0..5000 {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let o = *m.step(&a, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        if o.terminated() {
            assert_eq!(o.verdict.winner, Some(Agent::Left));
            assert_eq!(o.verdict.score, [5, 0]);
            return;
        }
    }
    panic!("the bout did not end");
}

/// Two still fencers, a 20-step bout and a 10-step overtime: the coin's holder wins on priority.
fn overtime_winner(seed: u64, episode: u64) -> (Option<Agent>, u64) {
    let mut m = Match::new(spec_with(
        "foil_cards",
        &[("time_limit", 20.0), ("overtime_steps", 10.0)],
        0.0,
    ));
    m.reset_episode(seed, 0, episode);
    loop {
        let o = *m
            .step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
            .unwrap();
        if o.terminated() {
            return (o.verdict.winner, m.state_hash());
        }
    }
}

#[test]
fn the_overtime_coin_follows_the_seed_and_replays_exactly() {
    let runs: Vec<(Option<Agent>, u64)> = (0..12).map(|s| overtime_winner(s, 0)).collect();
    // The same seed and episode: the same toss and the same final state, bit for bit.
    assert_eq!(runs[3], overtime_winner(3, 0));
    assert_eq!(runs[7], overtime_winner(7, 0));
    // Over seeds, both fencers win the toss (the physics is the same in every run: still fencers,
    // no start noise), so the draw, not the bodies, decides.
    assert!(runs.iter().any(|r| r.0 == Some(Agent::Left)), "{runs:?}");
    assert!(runs.iter().any(|r| r.0 == Some(Agent::Right)), "{runs:?}");
    assert!(runs.iter().all(|r| r.0.is_some()));
    // `piste rules run --seed S` draws what episode 0 of env 0 under S draws: the same holder.
    let rules = piste_rules::RuleSet::from_file_in(
        common::sport_file("foil_cards"),
        piste_sim::vocabulary(),
    )
    .unwrap();
    let params = rules
        .resolve_params(&[("time_limit".into(), 20.0), ("overtime_steps".into(), 10.0)])
        .unwrap();
    for (seed, (winner, _)) in runs.iter().enumerate() {
        let run = piste_rules::run_script(&rules, &params, &Script::default(), seed as u64);
        assert_eq!(run.verdict.winner, *winner, "seed {seed}: {run}");
    }
    // Another episode of the same seed tosses from a stream of its own.
    let episodes: Vec<Option<Agent>> = (0..12).map(|e| overtime_winner(3, e).0).collect();
    assert!(episodes.iter().any(|w| *w != episodes[0]), "{episodes:?}");
}
