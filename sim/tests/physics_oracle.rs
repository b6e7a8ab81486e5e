//! The physics oracle: piste's foil model against joint trajectories computed for the arena the paper
//! measured (fixtures/reference_trajectories.json). Two checks, as the fixture's source prescribes:
//! free-running from the start, every joint within 1e-4 over the first 50 steps; and restarting each
//! step from the reference state of the step before (the warm start carried over), within 1e-6 after
//! that one step, over all 200 steps.

use piste_sim::{Arena, NJ, SportModel};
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
    let order: Vec<&str> = v["joint_order"].as_array().unwrap().iter().map(|s| s.as_str().unwrap()).collect();
    // The fixture lists left's joints (0_) then right's (1_), each in piste's canonical order.
    for (i, name) in order.iter().enumerate() {
        let (prefix, joint) = (if i < NJ { "0_" } else { "1_" }, piste_sim::JOINTS[i % NJ]);
        assert!(name.starts_with(prefix) && name.contains(joint), "fixture joint {i} is {name}, expected {joint}");
    }
    let rows = |c: &Value, key: &str| -> Vec<Vec<f64>> {
        c[key].as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect()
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

fn both(arena: &Arena, f: impl Fn(&Arena, usize) -> [f64; NJ]) -> Vec<f64> {
    let mut out = f(arena, 0).to_vec();
    out.extend(f(arena, 1));
    out
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn free_running_matches_reference_over_50_steps() {
    let model = SportModel::load("foil").unwrap();
    for case in cases() {
        let mut arena = Arena::new(model.clone());
        let mut worst = 0.0f64;
        for t in 0..50 {
            let a = &case.actions[t];
            arena.step_controls(&a[..NJ], &a[NJ..]);
            let err = max_err(&both(&arena, Arena::joint_positions), &case.qpos[t]);
            worst = worst.max(err);
            assert!(err <= 1e-4, "{}: step {}: joint positions differ by {err:e}", case.name, t + 1);
        }
        eprintln!("{}: free-running worst joint error over 50 steps {worst:.2e}", case.name);
    }
}

#[test]
fn one_step_restarts_match_reference_over_200_steps() {
    let model = SportModel::load("foil").unwrap();
    for case in cases() {
        let mut arena = Arena::new(model.clone());
        let mut worst = 0.0f64;
        for t in 0..case.actions.len() {
            if t > 0 {
                for agent in 0..2 {
                    let q: [f64; NJ] = case.qpos[t - 1][agent * NJ..(agent + 1) * NJ].try_into().unwrap();
                    let v: [f64; NJ] = case.qvel[t - 1][agent * NJ..(agent + 1) * NJ].try_into().unwrap();
                    arena.set_joint_state(agent, &q, &v);
                }
            }
            let a = &case.actions[t];
            arena.step_controls(&a[..NJ], &a[NJ..]);
            let err = max_err(&both(&arena, Arena::joint_positions), &case.qpos[t]);
            worst = worst.max(err);
            assert!(err <= 1e-6, "{}: step {}: joint positions differ by {err:e} after one step", case.name, t + 1);
        }
        eprintln!("{}: restart worst joint error {worst:.2e}", case.name);
    }
}
