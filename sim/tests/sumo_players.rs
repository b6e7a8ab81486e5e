//! The built-in players on sumo: `random` draws from the ant's control range, [-1, 1] (fencing's
//! draws are the golden tests'); the scripted `pusher` walks to the opponent and pushes it out,
//! from either side, the same bits for the same seed; each sport's scripted players are refused on
//! the other's bodies.

mod common;

use piste_rules::Agent;
use piste_sim::{
    Batch, BatchSpec, Match, Player, PolicyState, SimulateArgs, SportModel, built_in_policy,
    simulate,
};

/// Bouts in each measured pairing: enough for a rate, few enough for a test.
const BOUTS: u64 = 20;

fn args(left: &str, right: &str, seed: u64) -> SimulateArgs {
    SimulateArgs {
        seed,
        episodes: BOUTS,
        n_envs: 4,
        random_init: 0.1,
        ..common::simulate_args("sumo", left, right)
    }
}

fn count(s: &piste_sim::Simulation, category: &str) -> u64 {
    s.counts.get(category).copied().unwrap_or(0)
}

#[test]
fn the_pusher_beats_a_stationary_ant_from_either_side() {
    let left = simulate(&args("pusher", "stationary", 0)).unwrap();
    let right = simulate(&args("stationary", "pusher", 0)).unwrap();
    eprintln!(
        "pusher v stationary: {:?}; stationary v pusher: {:?}",
        left.counts, right.counts
    );
    assert!(count(&left, "win") >= BOUTS * 3 / 4, "{:?}", left.counts);
    assert!(count(&right, "lose") >= BOUTS * 3 / 4, "{:?}", right.counts);
    assert!(left.mean_length < 500.0);
    // The same seed, the same bouts, on any number of threads.
    let again = simulate(&SimulateArgs {
        threads: 2,
        ..args("pusher", "stationary", 0)
    })
    .unwrap();
    assert_eq!(again.state_hash, left.state_hash);
    assert_eq!(again.counts, left.counts);
    assert_ne!(
        simulate(&args("pusher", "stationary", 1))
            .unwrap()
            .state_hash,
        left.state_hash
    );
}

#[test]
fn the_pusher_against_random_and_stationary_ants_against_each_other() {
    let random = simulate(&args("pusher", "random", 0)).unwrap();
    eprintln!("pusher v random: {:?}", random.counts);
    assert!(
        count(&random, "win") >= BOUTS * 3 / 4,
        "{:?}",
        random.counts
    );
    assert_eq!(
        simulate(&args("pusher", "random", 0)).unwrap().state_hash,
        random.state_hash
    );
    let still = simulate(&args("stationary", "stationary", 0)).unwrap();
    assert_eq!(count(&still, "draw"), BOUTS, "{:?}", still.counts);
    assert_eq!(still.mean_length, 500.0);
}

#[test]
fn random_draws_from_the_ants_range_over_the_whole_of_it() {
    let m = Match::new(common::spec("sumo"));
    let p = built_in_policy("random").unwrap();
    let sumo = p
        .for_model(m.spec().model())
        .expect("made for sumo's range");
    // Fencing's range is the one it is made with: there it plays as it is.
    assert!(p.for_model(&SportModel::load("foil").unwrap()).is_none());
    assert!(sumo.for_model(&SportModel::load("foil").unwrap()).is_some());
    let mut rng = piste_sim::episode_rng(1, 0, 0, piste_sim::RngStream::LeftPolicy);
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    let mut a = [0.0; 8];
    for _ in 0..500 {
        sumo.act(m.observation(Agent::Left), &mut rng, &mut a);
        lo = a.iter().copied().fold(lo, f64::min);
        hi = a.iter().copied().fold(hi, f64::max);
    }
    assert!(lo >= -1.0 && hi <= 1.0, "{lo} {hi}");
    assert!(lo < -0.99 && hi > 0.99, "{lo} {hi}");
}

#[test]
fn a_batch_plays_random_with_the_ants_range() {
    // Given a side, the batch plays the fitted player: its draws are the ant's [-1, 1], not
    // fencing's [-2, 2] clamped (which would hold a control at a bound a quarter of the time).
    let mut b = Batch::new(BatchSpec::new(
        common::spec_with("sumo", &[], 0.0),
        [
            Player::Policy(built_in_policy("random").unwrap()),
            Player::External,
        ],
    ))
    .unwrap();
    let Player::Policy(p) = b.player(0, Agent::Left).clone() else {
        panic!("a policy plays the left side");
    };
    let mut s = PolicyState {
        rng: piste_sim::episode_rng(1, 0, 0, piste_sim::RngStream::LeftPolicy),
        slot: vec![],
    };
    let mut a = [0.0; 8];
    let mut at_bound = 0;
    for _ in 0..100 {
        p.act_one(&[0.0; 32], &mut s, &mut a);
        at_bound += a.iter().filter(|v| v.abs() >= 1.0).count();
    }
    assert_eq!(at_bound, 0);
    // Set afresh for one env, it is fitted the same way.
    b.set_player(
        0,
        Agent::Right,
        Player::Policy(built_in_policy("random").unwrap()),
    )
    .unwrap();
}

#[test]
fn each_sport_s_scripted_players_are_refused_on_the_other_s_bodies() {
    let sumo = SportModel::load("sumo").unwrap();
    for name in ["lunge", "retreat"] {
        let e = built_in_policy(name)
            .unwrap()
            .check_fits(&sumo)
            .unwrap_err();
        assert!(e.to_string().contains("a sumo player has 32"), "{e}");
    }
    for sport in ["foil", "epee", "sabre"] {
        let e = built_in_policy("pusher")
            .unwrap()
            .check_fits(&SportModel::load(sport).unwrap())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "the built-in opponent `pusher` plays the `ant` of sumo (32 observations, 8 controls); \
                 a {sport} player is a `fencer` (60 observations, 10 controls)"
            )
        );
    }
    built_in_policy("pusher")
        .unwrap()
        .check_fits(&sumo)
        .unwrap();
    let refused = simulate(&SimulateArgs {
        rules: common::sport_file("foil").into(),
        ..args("pusher", "stationary", 0)
    })
    .unwrap_err()
    .to_string();
    assert!(
        refused.contains("`pusher` plays the `ant` of sumo"),
        "{refused}"
    );
}
