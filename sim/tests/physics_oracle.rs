//! The physics oracle: piste's foil model against joint trajectories computed for the arena the paper
//! measured (fixtures/reference_trajectories.json). Two checks, as the fixture's source prescribes:
//! free-running from the start, every joint within 1e-4 over the first 50 steps; and restarting each
//! step from the reference state of the step before (the warm start carried over), within 1e-6 after
//! that one step, over all 200 steps.

use std::sync::Arc;

use piste_sim::{Arena, FENCING_ACTION_SIZE, SportModel};
use serde_json::Value;

struct Case {
    name: String,
    actions: Vec<Vec<f64>>,
    qpos: Vec<Vec<f64>>,
    qvel: Vec<Vec<f64>>,
}

fn cases() -> Vec<Case> {
    let text = include_str!("fixtures/reference_trajectories.json");
    let v: Value = serde_json::from_str(text).unwrap();
    let order: Vec<&str> = v["joint_order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    // The fixture lists left's joints (0_) then right's (1_), each in piste's canonical order.
    for (i, name) in order.iter().enumerate() {
        let (prefix, joint) = (
            if i < FENCING_ACTION_SIZE { "0_" } else { "1_" },
            piste_sim::JOINTS[i % FENCING_ACTION_SIZE],
        );
        assert!(
            name.starts_with(prefix) && name.contains(joint),
            "fixture joint {i} is {name}, expected {joint}"
        );
    }
    let rows = |c: &Value, key: &str| -> Vec<Vec<f64>> {
        c[key]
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
    };
    v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Case {
            name: format!("seed {} ({})", c["seed"], c["kind"].as_str().unwrap_or("?")),
            actions: rows(c, "actions"),
            qpos: rows(c, "qpos"),
            qvel: rows(c, "qvel"),
        })
        .collect()
}

fn both(arena: &Arena, f: impl Fn(&Arena, usize) -> Vec<f64>) -> Vec<f64> {
    let mut out = f(arena, 0);
    out.extend(f(arena, 1));
    out
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The worst joint-position error of each step, free-running over the first 50 steps.
fn free_running(model: &Arc<SportModel>, case: &Case) -> Vec<f64> {
    let mut arena = Arena::new(model.clone());
    (0..50)
        .map(|t| {
            let a = &case.actions[t];
            arena.step_controls(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..]);
            max_err(&both(&arena, Arena::joint_positions), &case.qpos[t])
        })
        .collect()
}

/// The joint-position error after each one-step restart from the reference state of the step before.
fn restarts(model: &Arc<SportModel>, case: &Case) -> Vec<f64> {
    let mut arena = Arena::new(model.clone());
    (0..case.actions.len())
        .map(|t| {
            if t > 0 {
                for agent in 0..2 {
                    let q: [f64; FENCING_ACTION_SIZE] = case.qpos[t - 1]
                        [agent * FENCING_ACTION_SIZE..(agent + 1) * FENCING_ACTION_SIZE]
                        .try_into()
                        .unwrap();
                    let v: [f64; FENCING_ACTION_SIZE] = case.qvel[t - 1]
                        [agent * FENCING_ACTION_SIZE..(agent + 1) * FENCING_ACTION_SIZE]
                        .try_into()
                        .unwrap();
                    arena.set_joint_state(agent, &q, &v);
                }
            }
            let a = &case.actions[t];
            arena.step_controls(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..]);
            max_err(&both(&arena, Arena::joint_positions), &case.qpos[t])
        })
        .collect()
}

fn worst(errors: &[f64]) -> f64 {
    errors.iter().copied().fold(0.0, f64::max)
}

#[test]
fn free_running_matches_reference_over_50_steps() {
    let model = SportModel::load("foil").unwrap();
    for case in cases() {
        let errors = free_running(&model, &case);
        for (t, err) in errors.iter().enumerate() {
            assert!(
                *err <= 1e-4,
                "{}: step {}: joint positions differ by {err:e}",
                case.name,
                t + 1
            );
        }
        eprintln!(
            "{}: free-running worst joint error over 50 steps {:.2e}",
            case.name,
            worst(&errors)
        );
    }
}

#[test]
fn one_step_restarts_match_reference_over_200_steps() {
    let model = SportModel::load("foil").unwrap();
    for case in cases() {
        let errors = restarts(&model, &case);
        for (t, err) in errors.iter().enumerate() {
            assert!(
                *err <= 1e-6,
                "{}: step {}: joint positions differ by {err:e} after one step",
                case.name,
                t + 1
            );
        }
        eprintln!(
            "{}: restart worst joint error {:.2e}",
            case.name,
            worst(&errors)
        );
    }
}

/// A model text that differs from piste's foil model in one fact must fail one of the two checks.
fn assert_caught(what: &str, xml: String) {
    let model = SportModel::from_xml("foil", xml).unwrap();
    let (mut free, mut restart) = (0.0f64, 0.0f64);
    for case in cases() {
        free = free.max(worst(&free_running(&model, &case)));
        restart = restart.max(worst(&restarts(&model, &case)));
    }
    eprintln!("{what}: free-running {free:.2e}, restart {restart:.2e}");
    assert!(
        free > 1e-4 || restart > 1e-6,
        "{what} passed the oracle (free {free:e}, restart {restart:e})"
    );
}

fn foil_xml() -> String {
    piste_sim::mjcf("foil").unwrap()
}

fn replace_once(xml: &str, from: &str, to: &str) -> String {
    assert!(xml.contains(from), "the foil model has no `{from}`");
    xml.replacen(from, to, 1)
}

#[test]
fn oracle_catches_one_percent_more_damping() {
    assert_caught(
        "damping +1%",
        replace_once(
            &foil_xml(),
            r#"damping="1" limited"#,
            r#"damping="1.01" limited"#,
        ),
    );
}

#[test]
fn oracle_catches_one_percent_more_density() {
    assert_caught(
        "density +1%",
        replace_once(&foil_xml(), r#"density="300""#, r#"density="303""#),
    );
}

#[test]
fn oracle_catches_a_missing_contact_pair() {
    let pair = r#"<pair geom1="left/sword_blade" geom2="right/sword_blade"/>"#;
    assert_caught(
        "no blade-on-blade pair",
        replace_once(&foil_xml(), pair, ""),
    );
}

#[test]
fn oracle_catches_another_joint_range() {
    assert_caught(
        "elbow range",
        replace_once(
            &foil_xml(),
            r#"range="-0.6713 1.65""#,
            r#"range="-0.6 1.65""#,
        ),
    );
}
