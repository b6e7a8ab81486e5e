//! A match's contract: observations mirrored per fencer, rewards that add up, bad actions refused,
//! controls clamped, physics faults reported, the start pose and its noise.

mod common;

use common::{Actions, spec, spec_with};
use piste_rules::Agent;
use piste_sim::{FENCING_ACTION_SIZE, Fault, Match, OBS_QPOS, OBS_RATES, OBS_TIME, SimError};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn random_state(seed: u64) -> [([f64; FENCING_ACTION_SIZE], [f64; FENCING_ACTION_SIZE]); 2] {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut s = [([0.0; FENCING_ACTION_SIZE], [0.0; FENCING_ACTION_SIZE]); 2];
    for (q, v) in s.iter_mut() {
        for i in 0..FENCING_ACTION_SIZE {
            q[i] = rng.random_range(-0.3..0.3);
            v[i] = rng.random_range(-1.0..1.0);
        }
    }
    s
}

fn close(a: &[f32], b: &[f32], tol: f32) -> Result<(), String> {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        if (x - y).abs() > tol {
            return Err(format!("value {i}: {x} vs {y}"));
        }
    }
    Ok(())
}

#[test]
fn a_state_and_its_mirror_image_give_the_fencers_identical_observations() {
    for seed in 0..5 {
        let state = random_state(seed);
        let mut m = Match::new(spec("foil"));
        m.set_joint_state(Agent::Left, &state[0].0, &state[0].1);
        m.set_joint_state(Agent::Right, &state[1].0, &state[1].1);
        let mut mirror = Match::new(spec("foil"));
        mirror.set_joint_state(Agent::Left, &state[1].0, &state[1].1);
        mirror.set_joint_state(Agent::Right, &state[0].0, &state[0].1);
        close(
            m.observation(Agent::Left),
            mirror.observation(Agent::Right),
            1e-5,
        )
        .unwrap();
        close(
            m.observation(Agent::Right),
            mirror.observation(Agent::Left),
            1e-5,
        )
        .unwrap();
        // Not trivially equal: the two fencers of one state see different things.
        assert!(
            close(
                m.observation(Agent::Left),
                m.observation(Agent::Right),
                1e-5
            )
            .is_err()
        );
    }
}

#[test]
fn mirror_symmetry_holds_after_stepping_with_mirrored_actions() {
    let state = random_state(9);
    let mut m = Match::new(spec("foil"));
    let mut mirror = Match::new(spec("foil"));
    m.set_joint_state(Agent::Left, &state[0].0, &state[0].1);
    m.set_joint_state(Agent::Right, &state[1].0, &state[1].1);
    mirror.set_joint_state(Agent::Left, &state[1].0, &state[1].1);
    mirror.set_joint_state(Agent::Right, &state[0].0, &state[0].1);
    let mut actions = Actions::new(3);
    for _ in 0..20 {
        let (l, r) = actions.next();
        m.step(&l, &r).unwrap();
        mirror.step(&r, &l).unwrap();
        close(
            m.observation(Agent::Left),
            mirror.observation(Agent::Right),
            1e-4,
        )
        .unwrap();
    }
}

#[test]
fn velocity_features_have_no_spike_after_a_reset() {
    let mut m = Match::new(spec("foil"));
    let mut actions = Actions::new(5);
    for _ in 0..30 {
        let (l, r) = actions.next();
        m.step(&l, &r).unwrap();
    }
    m.reset_next();
    // At rest in the on-guard pose every rate is exactly zero.
    let obs = m.observation(Agent::Left);
    assert!(
        obs[OBS_RATES..].iter().all(|v| *v == 0.0),
        "rates after reset: {:?}",
        &obs[OBS_RATES..]
    );
    assert_eq!(obs[OBS_TIME], 0.0);
}

#[test]
fn velocity_features_are_time_derivatives_of_the_vectors() {
    // A central difference over one small physics-free interval: pose, then pose moved by v * dt.
    let state = random_state(4);
    let dt = 1e-4;
    let mut a = Match::new(spec("foil"));
    let mut b = Match::new(spec("foil"));
    for (agent, (q, v)) in [Agent::Left, Agent::Right].into_iter().zip(state) {
        a.set_joint_state(agent, &q, &v);
        let moved: [f64; FENCING_ACTION_SIZE] = std::array::from_fn(|i| q[i] + v[i] * dt);
        b.set_joint_state(agent, &moved, &v);
    }
    let (oa, ob) = (a.observation(Agent::Left), b.observation(Agent::Left));
    for i in 0..18 {
        let fd = (f64::from(ob[24 + i]) - f64::from(oa[24 + i])) / dt;
        let analytic = f64::from(oa[OBS_RATES + i]);
        assert!(
            (fd - analytic).abs() < 2e-2 * (1.0 + analytic.abs()),
            "rate {i}: finite difference {fd} vs {analytic}"
        );
    }
}

#[test]
fn time_feature_counts_steps_over_the_time_limit() {
    let mut m = Match::new(spec_with("foil", &[("time_limit", 200.0)], 0.0));
    for _ in 0..10 {
        m.step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
            .unwrap();
    }
    assert!((m.observation(Agent::Right)[OBS_TIME] - 10.0 / 200.0).abs() < 1e-7);
}

#[test]
fn rewards_are_the_match_reward_plus_the_terms_exactly() {
    let mut m = Match::new(spec_with("foil", &[], 0.1));
    let mut actions = Actions::new(8);
    for _ in 0..700 {
        let (l, r) = actions.next();
        let o = *m.step(&l, &r).unwrap();
        for agent in Agent::BOTH {
            let sum = m
                .term_values(agent)
                .iter()
                .fold(o.verdict.match_reward[agent.index()], |acc, t| acc + t);
            assert_eq!(m.reward(agent).to_bits(), sum.to_bits());
        }
        if o.terminated() {
            break;
        }
    }
}

#[test]
fn bad_actions_are_refused_and_nothing_is_stepped() {
    let mut m = Match::new(spec("foil"));
    let before = m.state_hash();
    let short = [0.0; 9];
    assert!(matches!(
        m.step(&short, &[0.0; FENCING_ACTION_SIZE]),
        Err(SimError::ActionShape {
            expected: 10,
            got: 9,
            ..
        })
    ));
    let mut nan = [0.0; FENCING_ACTION_SIZE];
    nan[3] = f64::NAN;
    assert!(matches!(
        m.step(&[0.0; FENCING_ACTION_SIZE], &nan),
        Err(SimError::ActionNotFinite { index: 3, .. })
    ));
    let mut inf = [0.0; FENCING_ACTION_SIZE];
    inf[0] = f64::INFINITY;
    let err = m.step(&inf, &[0.0; FENCING_ACTION_SIZE]).unwrap_err();
    assert!(err.to_string().contains("left"), "{err}");
    assert_eq!(m.state_hash(), before);
    assert_eq!(m.step_count(), 0);
}

#[test]
fn out_of_range_controls_are_clamped() {
    let mut a = Match::new(spec("foil"));
    let mut b = Match::new(spec("foil"));
    let big = [5.0, -7.0, 2.5, -2.0, 1.0, 100.0, -100.0, 0.5, 3.0, -3.0];
    let clamped = big.map(|v: f64| v.clamp(-2.0, 2.0));
    for _ in 0..10 {
        a.step(&big, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        b.step(&clamped, &[0.0; FENCING_ACTION_SIZE]).unwrap();
    }
    assert_eq!(a.state_hash(), b.state_hash());
    assert_eq!(a.controls()[0], clamped);
}

#[test]
fn a_physics_divergence_ends_the_episode_and_says_so() {
    let mut m = Match::new(spec("foil"));
    let q = [0.0; FENCING_ACTION_SIZE];
    let mut v = [0.0; FENCING_ACTION_SIZE];
    v[2] = 1e300;
    m.set_joint_state(Agent::Left, &q, &v);
    let o = *m
        .step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
        .unwrap();
    assert_eq!(o.fault, Some(Fault::PhysicsDivergence));
    assert!(o.terminated());
    assert!(
        m.step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
            .is_err(),
        "a finished episode is not stepped further"
    );
}

#[test]
fn the_stationary_start_pose_is_every_joint_at_zero() {
    let m = Match::new(spec("foil"));
    for agent in Agent::BOTH {
        assert!(
            m.observation(agent)[OBS_QPOS..OBS_QPOS + 2 * FENCING_ACTION_SIZE]
                .iter()
                .all(|x| *x == 0.0)
        );
    }
}
