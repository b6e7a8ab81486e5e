//! Sumo, the first sport whose model is a model file: the engine loads `sim/models/sumo.xml` as it
//! is and derives its layout from the naming scheme (each ant's 15 positions, 14 velocities and 8
//! motors, the 32-value mirrored observation of docs/observation.md), `rules/sports/sumo.rules`
//! checks clean against the model's vocabulary, and a bout plays to an outcome: a draw at the time
//! limit, a loss for an ant out of the ring, the same bits for the same seed.

mod common;

use std::sync::Arc;

use piste_rules::{Agent, RuleSet};
use piste_sim::{
    Match, MatchSpec, ObservationKind, Policy, SimulateArgs, SportModel, built_in_policy, mjcf,
    simulate, vocabulary,
};
use sha2::{Digest, Sha256};

const ACT: usize = 8;

fn sumo(random_init: f64) -> MatchSpec {
    common::spec_with("sumo", &[], random_init)
}

/// Sumo from the model file's own start: the start's turn switched off (`turn_max` 0).
fn sumo_unturned(random_init: f64) -> MatchSpec {
    common::spec_with("sumo", &[("turn_max", 0.0)], random_init)
}

#[test]
fn the_sumo_model_is_the_model_file_with_its_layout_read_from_the_names() {
    let path = format!("{}/models/sumo.xml", env!("CARGO_MANIFEST_DIR"));
    let file = std::fs::read_to_string(path).unwrap();
    assert_eq!(mjcf("sumo").unwrap(), file);
    let model = SportModel::load("sumo").unwrap();
    let sha = piste_sim::to_hex(&Sha256::digest(file.as_bytes()));
    assert_eq!(piste_sim::to_hex(&model.hash), sha);
    assert_eq!(model.player.name, "ant");
    assert_eq!(model.player.sha256, sha);
    assert_ne!(model.player, SportModel::load("foil").unwrap().player);
    // A free joint (7 positions, 6 velocities) and 8 hinges; 8 motors.
    assert_eq!(model.layout.joint_sizes(), (15, 14));
    assert_eq!((model.obs_size(), model.action_size()), (15 + 14 + 3, ACT));
    assert!(matches!(
        model.layout.observation,
        ObservationKind::ModelFile { .. }
    ));
    for (agent, prefix) in ["left/", "right/"].iter().enumerate() {
        let ids = &model.layout.players[agent];
        for (k, a) in ids.motor.iter().enumerate() {
            let name = model
                .mj
                .id_to_name(mujoco_rs::prelude::MjtObjBase::mjOBJ_ACTUATOR, *a)
                .unwrap();
            assert!(name.starts_with(prefix), "{name}");
            assert_eq!(ids.ctrl_range[k], [-1.0, 1.0]);
        }
    }
}

#[test]
fn sumo_rules_check_clean_against_the_models_vocabulary() {
    let rules = RuleSet::from_file_in(common::sport_file("sumo"), vocabulary())
        .unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(rules.model(), "sumo");
    let warnings = rules.warnings();
    assert!(warnings.warnings.is_empty(), "{warnings}");
    // A name of the fencer's is not sumo's, and the checker says which model refused it.
    let typo = "agents left, right\nmodel sumo\nevent e = when z(self.sword_tip) < 0\n";
    let dir = std::env::temp_dir().join(format!("piste-sumo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("typo.rules");
    std::fs::write(&file, typo).unwrap();
    let err = RuleSet::from_file_in(&file, vocabulary()).unwrap_err();
    assert!(
        err.to_string().contains("sumo model has no such geom"),
        "{err}"
    );
}

#[test]
fn the_vocabulary_holds_an_ants_parts_and_the_tatami() {
    let parts = vocabulary().model("sumo").unwrap();
    assert!(parts.fencer.iter().any(|p| p == "torso"));
    assert!(!parts.fencer.iter().any(|p| p.contains('/')));
    assert!(parts.arena.iter().any(|p| p == "tatami"));
    assert!(parts.can_touch("front_left_shin", "torso"));
    assert!(parts.can_touch_arena("back_right_shin", "tatami"));
    // Its bodies are points too (a fencer's are not: fencing's points are its geoms).
    assert_eq!(parts.bodies.len(), 9);
    assert!(parts.is_point("front_left_thigh") && parts.sites.is_empty());
    assert!(vocabulary().model("foil").unwrap().bodies.is_empty());
}

#[test]
fn both_ants_observe_the_same_values_at_the_mirrored_start() {
    let m = Match::new(sumo_unturned(0.0));
    let (l, r) = (m.observation(Agent::Left), m.observation(Agent::Right));
    assert_eq!(l.len(), 32);
    // Own torso at (-1.15, 0, 1.25), unrotated, every hinge at 0, at rest; the opponent 2.3 ahead.
    assert_eq!(&l[..7], &[-1.15, 0.0, 1.25, 1.0, 0.0, 0.0, 0.0]);
    assert_eq!(&l[29..], &[2.3, 0.0, 0.0]);
    assert_eq!(l, r);
}

#[test]
fn mirrored_controls_give_mirrored_observations() {
    let mut m = Match::new(sumo_unturned(0.0));
    let policy = random_for(&m);
    let mut rng = piste_sim::episode_rng(3, 0, 0, piste_sim::RngStream::StartNoise);
    let mut a = [0.0; ACT];
    let mut worst = 0.0f32;
    let mut steps = 0;
    // Up to 40 steps, or until the mirrored ants leave the ring together.
    while steps < 40 && !m.outcome().terminated() {
        policy.act(m.observation(Agent::Left), &mut rng, &mut a);
        m.step(&a, &a).unwrap();
        steps += 1;
        let (l, r) = (m.observation(Agent::Left), m.observation(Agent::Right));
        for (x, y) in l.iter().zip(r) {
            worst = worst.max((x - y).abs());
        }
    }
    assert!(steps >= 20, "the bout ended after {steps} steps");
    // The right ant is the left one turned by pi, so only rounding tells the two apart (about
    // 2e-12 over these steps; an unmirrored orientation would differ by 1).
    assert!(
        worst < 1e-6,
        "left and right observations differ by {worst}"
    );
}

/// The built-in `random` player as the engine plays it in `m`'s sport: drawing from the ant's [-1, 1].
fn random_for(m: &Match) -> Arc<dyn Policy> {
    let p = built_in_policy("random").unwrap();
    p.for_model(m.spec().model())
        .expect("sumo's range is not fencing's")
}

/// Plays a match of random players from `seed` to its end; the state hash after every step.
fn random_bout(seed: u64) -> (Vec<u64>, Match) {
    let mut m = Match::new(sumo(0.1));
    m.reset_episode(seed, 0, 0);
    let policy = random_for(&m);
    let mut rngs = [Agent::Left, Agent::Right].map(|a| {
        piste_sim::episode_rng(seed, 0, a.index() as u64, piste_sim::RngStream::LeftPolicy)
    });
    let (mut left, mut right) = ([0.0; ACT], [0.0; ACT]);
    let mut hashes = Vec::new();
    while !m.outcome().terminated() {
        policy.act(m.observation(Agent::Left), &mut rngs[0], &mut left);
        policy.act(m.observation(Agent::Right), &mut rngs[1], &mut right);
        m.step(&left, &right).unwrap();
        hashes.push(m.state_hash());
    }
    (hashes, m)
}

#[test]
fn a_sumo_bout_is_the_same_bits_for_the_same_seed() {
    let (a, end_a) = random_bout(7);
    let (b, end_b) = random_bout(7);
    assert_eq!(a, b);
    assert_eq!(end_a.arena().data().qpos(), end_b.arena().data().qpos());
    assert_eq!(
        end_a.observation(Agent::Right),
        end_b.observation(Agent::Right)
    );
    // Another seed starts elsewhere: the hashes are not a constant.
    let (c, _) = random_bout(8);
    assert_ne!(a[0], c[0]);
}

#[test]
fn two_stationary_ants_draw_at_the_time_limit() {
    let mut m = Match::new(sumo(0.0));
    let zero = [0.0; ACT];
    let mut steps = 0;
    while !m.outcome().terminated() {
        m.step(&zero, &zero).unwrap();
        steps += 1;
    }
    let o = *m.outcome();
    assert_eq!(steps, 500);
    assert_eq!(o.fault, None);
    assert_eq!(o.verdict.winner, None);
    let rules = m.spec().rules().clone();
    assert_eq!(rules.cause_name(o.verdict.cause.unwrap()), "time_limit");
    assert_eq!(o.verdict.match_reward, [-1000.0, -1000.0]);
    // Both still stand on the tatami, inside the ring.
    for agent in [Agent::Left, Agent::Right] {
        let q = m.arena().joint_positions(agent.index());
        assert!(q[0].abs().max(q[1].abs()) < 2.0 && q[2] > 0.75, "{q:?}");
    }
}

/// A match with the left ant's torso placed at `x` (on the x axis, at the start's height and
/// orientation, at rest), stepped with zero controls until it ends or `steps` pass.
fn left_placed_at(x: f64, steps: u32) -> Match {
    let mut m = Match::new(sumo_unturned(0.0));
    let mut q = m.arena().joint_positions(0);
    q[0] = x;
    m.set_joint_state(Agent::Left, &q, &[0.0; 14]);
    let zero = [0.0; ACT];
    for _ in 0..steps {
        if m.step(&zero, &zero).unwrap().terminated() {
            break;
        }
    }
    m
}

#[test]
fn an_ant_out_of_the_ring_loses() {
    // Beyond the ring's 2.1, still above the tatami (its half-width is 2.3): out, not fallen.
    let m = left_placed_at(-2.15, 500);
    let o = *m.outcome();
    assert_eq!(m.step_count(), 1);
    assert_eq!(o.verdict.winner, Some(Agent::Right));
    let rules = m.spec().rules().clone();
    assert_eq!(rules.cause_name(o.verdict.cause.unwrap()), "ring_out");
    assert_eq!(o.verdict.match_reward, [-2000.0, 2000.0]);
    // Just inside the ring's 2.1 the first step is no ring-out (the ant tips off later).
    let inside = left_placed_at(-2.08, 1);
    assert!(!inside.outcome().terminated());
}

#[test]
fn an_ant_pushed_off_the_tatami_loses() {
    // The left ant thrown west at 3 m/s from the file's start slides and tumbles out of the ring.
    let mut m = Match::new(sumo_unturned(0.0));
    let q = m.arena().joint_positions(0);
    let mut v = [0.0; 14];
    v[0] = -3.0;
    m.set_joint_state(Agent::Left, &q, &v);
    let zero = [0.0; ACT];
    while !m.step(&zero, &zero).unwrap().terminated() {}
    let o = *m.outcome();
    assert!(m.step_count() < 100, "ended at step {}", m.step_count());
    assert_eq!(o.verdict.winner, Some(Agent::Right));
    assert_eq!(o.verdict.match_reward, [-2000.0, 2000.0]);
}

#[test]
fn at_rest_the_shaped_terms_are_the_push_penalty_alone() {
    let m = Match::new(sumo(0.0));
    let spec = Arc::clone(m.spec().rules());
    assert_eq!(spec.reward_terms().len(), 3);
    let mut m = m;
    let zero = [0.0; ACT];
    m.step(&zero, &zero).unwrap();
    let terms = m.term_values(Agent::Left).to_vec();
    assert!(terms.iter().all(|t| t.is_finite()), "{terms:?}");
    // At rest, zero controls: no control cost, no move bonus; the push penalty is 10 exp(-1.15).
    assert_eq!(terms[0], 0.0);
    assert!(terms[1].abs() < 1e-9, "{terms:?}");
    let push = terms[2];
    assert!((push + 10.0 * (-1.15f64).exp()).abs() < 0.05, "{push}");
}

fn simulate_sumo(left: &str, right: &str, seed: u64) -> piste_sim::Simulation {
    simulate_threads(left, right, seed, 1)
}

fn simulate_threads(left: &str, right: &str, seed: u64, threads: usize) -> piste_sim::Simulation {
    simulate(&simulate_args(left, right, seed, threads)).unwrap()
}

fn simulate_args(left: &str, right: &str, seed: u64, threads: usize) -> SimulateArgs {
    SimulateArgs {
        seed,
        episodes: 4,
        n_envs: 2,
        threads,
        random_init: 0.1,
        ..common::simulate_args("sumo", left, right)
    }
}

#[test]
fn simulate_plays_sumo_with_the_built_in_players_to_outcomes() {
    // Stationary ants, even from a noisy, turned start, stand their ground until the time limit.
    let still = simulate_sumo("stationary", "stationary", 0);
    assert_eq!(still.counts["draw"], 4, "{:?}", still.counts);
    assert_eq!(still.mean_length, 500.0);
    // Random controls throw an ant about: most bouts are decided before the time limit (about 9 in
    // 10: 35 of the first 40 of seed 0; three of these four).
    let random = simulate_sumo("stationary", "random", 0);
    let decided = random.counts["win"] + random.counts["lose"];
    assert!(decided >= 3, "{:?}", random.counts);
    assert!(random.mean_length < 500.0);
    // The turn is part of the start: without it the same seed plays other matches.
    let mut args = simulate_args("stationary", "random", 0, 1);
    args.sets = vec!["turn_max=0".into()];
    let unturned = simulate(&args).unwrap();
    // The same seed gives the same matches, turned the same way, at 1 and 2 threads.
    assert_ne!(random.state_hash, unturned.state_hash);
    assert_eq!(
        simulate_sumo("stationary", "random", 0).state_hash,
        random.state_hash
    );
    let two = simulate_threads("stationary", "random", 0, 2);
    assert_eq!(two.state_hash, random.state_hash, "2 threads");
    assert_ne!(
        simulate_sumo("stationary", "random", 1).state_hash,
        random.state_hash
    );
}

#[test]
fn a_recorded_sumo_bout_re_simulates_to_the_bit() {
    let dir = std::env::temp_dir().join(format!("piste-sumo-replay-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut args = simulate_args("random", "random", 5, 1);
    args.record = Some(dir.clone());
    args.record_count = Some(2);
    simulate(&args).unwrap();
    for k in 0..2 {
        let path = dir.join(format!("match_{k:06}.replay"));
        let replay = piste_sim::Replay::load(&path).unwrap();
        // Sumo's replays hold 8 controls per player per step.
        assert_eq!(replay.header.action_size, ACT);
        let (v, _) = piste_sim::verify_file(&path, None).unwrap();
        assert!(
            matches!(v, piste_sim::Verification::Identical { .. }),
            "match {k}: {v:?}"
        );
    }
    // One left control of step 3 turned the other way (a step holds left's 8, then right's 8) is
    // caught: by a state hash that differs, or, where the changed bout ends before the replay's
    // first stored hash, by controls left over past its end.
    let path = dir.join("match_000000.replay");
    let mut replay = piste_sim::Replay::load(&path).unwrap();
    let c = &mut replay.controls[2 * 2 * ACT + 1];
    *c = if *c > 0.0 { -0.5 } else { 0.5 };
    let changed = dir.join("changed.replay");
    replay.save(&changed).unwrap();
    let verdict = piste_sim::verify_file(&changed, None);
    assert!(
        matches!(
            verdict,
            Ok((piste_sim::Verification::Differs { .. }, _))
                | Err(piste_sim::ReplayMatchError::Sim(
                    piste_sim::SimError::ReplayPastEnd { .. }
                ))
        ),
        "{verdict:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The left and right torsos' (x, y) and the left torso's heading (radians) after a reset.
fn start_of(m: &Match) -> ([f64; 2], [f64; 2], f64) {
    let (l, r) = (m.arena().joint_positions(0), m.arena().joint_positions(1));
    // The yaw of a turn about z alone, quaternion (w, 0, 0, z).
    let heading = 2.0 * l[6].atan2(l[3]);
    ([l[0], l[1]], [r[0], r[1]], heading)
}

#[test]
fn the_start_is_turned_about_the_centre_by_an_angle_drawn_per_episode() {
    let mut m = Match::new(sumo(0.0));
    let mut angles = Vec::new();
    for episode in 0..12 {
        m.reset_episode(4, 1, episode);
        let (l, r, heading) = start_of(&m);
        // At radius 1.15, opposite each other, at the file's height; the left ant faces the centre
        // (its heading is the direction from it to the right ant) and the right one is the left
        // turned by pi.
        assert!(((l[0].hypot(l[1])) - 1.15).abs() < 1e-12, "{l:?}");
        assert!(
            (l[0] + r[0]).abs() < 1e-12 && (l[1] + r[1]).abs() < 1e-12,
            "{l:?} {r:?}"
        );
        assert_eq!(m.arena().joint_positions(0)[2], 1.25);
        let to_right = (r[1] - l[1]).atan2(r[0] - l[0]);
        let off = (heading - to_right).rem_euclid(std::f64::consts::TAU);
        assert!(
            off.min(std::f64::consts::TAU - off) < 1e-9,
            "{heading} {to_right}"
        );
        assert_eq!(m.observation(Agent::Left), m.observation(Agent::Right));
        angles.push(l[1].atan2(l[0]));
    }
    // The angle varies over the episodes and covers the circle (12 draws from U(0, 360) degrees fall
    // in at least three quadrants unless the draw is broken).
    let quadrants: std::collections::BTreeSet<i32> = angles
        .iter()
        .map(|a| (a.rem_euclid(std::f64::consts::TAU) / std::f64::consts::FRAC_PI_2) as i32)
        .collect();
    assert!(quadrants.len() >= 3, "{angles:?}");
    // The same seed, env and episode turn the same way, to the bit, in a fresh match.
    let mut again = Match::new(sumo(0.0));
    again.reset_episode(4, 1, 5);
    m.reset_episode(4, 1, 5);
    assert_eq!(m.arena().data().qpos(), again.arena().data().qpos());
    assert_eq!(m.state_hash(), again.state_hash());
    // Another seed turns another way.
    again.reset_episode(5, 1, 5);
    assert_ne!(start_of(&m).0, start_of(&again).0);
}

#[test]
fn a_turn_of_zero_is_the_model_files_start() {
    let m = Match::new(sumo_unturned(0.0));
    let (l, r, heading) = start_of(&m);
    assert_eq!((l, r, heading), ([-1.15, 0.0], [1.15, 0.0], 0.0));
    assert_eq!(&m.arena().joint_positions(1)[3..7], &[0.0, 0.0, 0.0, 1.0]);
}

#[test]
fn sumos_start_noise_is_uniform_on_positions_and_normal_on_velocities() {
    let r = 0.1;
    let mut m = Match::new(sumo_unturned(r));
    let home = m.spec().model().layout.home.clone().unwrap();
    let (mut beyond, mut n) = (0, 0);
    for episode in 0..20 {
        m.reset_episode(0, 0, episode);
        for (agent, home) in home.iter().enumerate() {
            let q = m.arena().joint_positions(agent);
            for (x, h) in q.iter().zip(home) {
                assert!((x - h).abs() <= r + 1e-12, "{x} from {h}");
            }
        }
        // Both ants' velocities.
        let v = m.arena().data().qvel();
        beyond += v.iter().filter(|x| x.abs() > r).count();
        n += v.len();
    }
    // N(0, 0.1) puts about 32% of the draws beyond 0.1; U(-0.1, 0.1) none.
    let share = beyond as f64 / n as f64;
    assert!((0.25..0.40).contains(&share), "{share}");
}

#[test]
fn a_turn_that_cannot_be_made_is_refused() {
    // Overrides that reverse the range or widen it past a full turn.
    let rules = common::rules("sumo");
    for bad in [-10.0, 400.0] {
        let params = rules
            .resolve_params(&[("turn_max".to_string(), bad)])
            .unwrap();
        let err = MatchSpec::new(rules.clone(), params, 0.0).unwrap_err();
        assert!(err.to_string().contains("start turn"), "{err}");
    }
    // A fencer has no free root to turn.
    let dir = std::env::temp_dir().join(format!("piste-sumo-turn-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("turned_foil.rules");
    let foil = std::fs::read_to_string(common::sport_file("foil")).unwrap();
    std::fs::write(&file, format!("{foil}\nstart turn uniform(0, 90)\n")).unwrap();
    let rules = Arc::new(RuleSet::from_file(&file).unwrap_or_else(|d| panic!("{d}")));
    let params = rules.resolve_params(&[]).unwrap();
    let err = MatchSpec::new(rules, params, 0.0).unwrap_err();
    assert!(err.to_string().contains("no free root joint"), "{err}");
    // A reversed range in the file itself is refused where it is written.
    std::fs::write(&file, format!("{foil}\nstart turn uniform(90, 0)\n")).unwrap();
    let err = RuleSet::from_file(&file).unwrap_err();
    assert!(err.to_string().contains("U(90, 0)"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
