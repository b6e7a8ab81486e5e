//! `make bench`, engine part: env steps per second of piste's match and batch against the ceiling, a
//! bare `mj_step` loop on the same model with random controls and 5 substeps per env step. The
//! configurations run interleaved, round after round, so machine noise hits them alike; each figure is
//! the median over the rounds, and each ratio is taken against a baseline of the same run.

use std::sync::Arc;
use std::time::Instant;

use mujoco_rs::mujoco_c::{mj_resetData, mj_step};
use mujoco_rs::prelude::*;
use piste_rules::{Agent, RuleSet};
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, MatchSpec, Outputs,
    Player, SportModel, built_in_policy,
};

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const ROUNDS: usize = 7;

fn spec() -> MatchSpec {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../rules/sports/foil.rules");
    let rules = RuleSet::from_file(path).unwrap_or_else(|d| panic!("{d}"));
    let params = rules.default_params();
    MatchSpec::new(Arc::new(rules), params, 0.0).expect("foil builds")
}

/// A fixed workload: random controls for both fencers, and the steps after which the match ended
/// (a touch, an out, the time limit). The ceiling and the match both play exactly this, so they
/// simulate the same states and the difference between them is what piste adds to the physics.
struct Workload {
    actions: Vec<[f64; 2 * FENCING_ACTION_SIZE]>,
    ends: Vec<bool>,
}

fn workload(spec: &MatchSpec, steps: usize) -> Workload {
    let mut m = Match::new(spec.clone());
    let mut rng = Pcg64Mcg::seed_from_u64(1);
    let mut w = Workload {
        actions: Vec::with_capacity(steps),
        ends: Vec::with_capacity(steps),
    };
    for _ in 0..steps {
        let mut a = [0.0; 2 * FENCING_ACTION_SIZE];
        for v in a.iter_mut() {
            *v = rng.random_range(-2.0..=2.0);
        }
        let done = m
            .step(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..])
            .expect("valid actions")
            .terminated();
        if done {
            m.reset_next();
        }
        w.actions.push(a);
        w.ends.push(done);
    }
    w
}

/// Env steps per second of the bare physics loop: controls in, 5 `mj_step`s, reset where the match ended.
fn ceiling(model: &Arc<SportModel>, w: &Workload) -> f64 {
    let mut d = MjData::new(model.mj.clone());
    let layout = &model.layout;
    let t = Instant::now();
    for (a, end) in w.actions.iter().zip(&w.ends) {
        let ctrl = d.ctrl_mut();
        for agent in 0..2 {
            for i in 0..FENCING_ACTION_SIZE {
                ctrl[layout.players[agent].motor[i]] = a[agent * FENCING_ACTION_SIZE + i];
            }
        }
        for _ in 0..5 {
            // SAFETY: model and data belong together.
            unsafe { mj_step(model.mj.ffi(), d.ffi_mut()) };
        }
        if *end {
            // SAFETY: as above.
            unsafe { mj_resetData(model.mj.ffi(), d.ffi_mut()) };
        }
    }
    w.actions.len() as f64 / t.elapsed().as_secs_f64()
}

/// Env steps per second (summed) of two bare loops on two threads at once: what this machine's cores
/// give to two fully independent physics loops, the bound for any two-thread speedup.
fn two_ceilings(model: &Arc<SportModel>, w: &Workload) -> f64 {
    let t = Instant::now();
    std::thread::scope(|s| {
        let a = s.spawn(|| ceiling(model, w));
        let b = s.spawn(|| ceiling(model, w));
        a.join().expect("thread");
        b.join().expect("thread");
    });
    2.0 * w.actions.len() as f64 / t.elapsed().as_secs_f64()
}

/// Env steps per second of one match on one thread: physics, events, referee, observations, rewards.
fn one_match(spec: &MatchSpec, w: &Workload) -> f64 {
    let mut m = Match::new(spec.clone());
    let t = Instant::now();
    let mut sink = 0.0f64;
    for a in &w.actions {
        let done = m
            .step(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..])
            .expect("valid actions")
            .terminated();
        sink += m.reward(Agent::Left) + f64::from(m.observation(Agent::Right)[0]);
        if done {
            m.reset_next();
        }
    }
    std::hint::black_box(sink);
    w.actions.len() as f64 / t.elapsed().as_secs_f64()
}

/// Env steps per second (summed over envs) of a batch with random play on both sides.
fn batch(spec: &MatchSpec, n: usize, threads: usize, steps: usize) -> f64 {
    let random = Player::Policy(built_in_policy("random").expect("built in"));
    let mut b = Batch::new(
        BatchSpec::new(spec.clone(), [random.clone(), random])
            .n_envs(n)
            .threads(threads)
            .auto_reset(true),
    )
    .expect("batch builds");
    let terms = b.n_terms();
    let (mut obs, mut fin) = (
        vec![0f32; n * 2 * FENCING_OBS_SIZE],
        vec![0f32; n * 2 * FENCING_OBS_SIZE],
    );
    let (mut rew, mut tr) = (vec![0f32; n * 2], vec![0f32; n * 2 * terms]);
    let (mut te, mut tu) = (vec![0u8; n], vec![0u8; n]);
    let mut info = vec![EnvInfo::default(); n];
    let mut actions = vec![0f64; n * 2 * FENCING_ACTION_SIZE];
    b.reset(1, &mut obs).expect("reset");
    let rounds = steps / n;
    let t = Instant::now();
    for _ in 0..rounds {
        let mut out = Outputs {
            obs: &mut obs,
            rewards: &mut rew,
            terminated: &mut te,
            truncated: &mut tu,
            final_obs: &mut fin,
            terms: &mut tr,
            info: &mut info,
        };
        b.step(&mut actions, &mut out).expect("step");
    }
    (rounds * n) as f64 / t.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let steps = if quick { 2_000 } else { 20_000 };
    let spec = spec();
    let model = spec.model().clone();
    let w = workload(&spec, steps);
    let mut results: Vec<(&str, Vec<f64>)> = vec![
        ("ceiling: bare mj_step loop, 1 thread", vec![]),
        ("match, 1 thread", vec![]),
        ("batch of 64, 1 thread", vec![]),
        ("batch of 64, 2 threads", vec![]),
        ("machine: 2 bare loops on 2 threads at once", vec![]),
    ];
    for _ in 0..ROUNDS {
        results[0].1.push(ceiling(&model, &w));
        results[1].1.push(one_match(&spec, &w));
        results[2].1.push(batch(&spec, 64, 1, 4 * steps));
        results[3].1.push(batch(&spec, 64, 2, 4 * steps));
        results[4].1.push(two_ceilings(&model, &w));
    }
    let med: Vec<f64> = results.iter().map(|(_, v)| median(v.clone())).collect();
    println!("engine benchmark: foil, random controls on both sides, 5 physics steps per env step");
    println!(
        "median of {ROUNDS} interleaved rounds; ceiling and match replay one workload of {steps} env steps"
    );
    println!(
        "(same controls, same resets, so the same states); each batch config runs {} env steps a round",
        4 * steps
    );
    println!(
        "{:<40} {:>14} {:>10} {:>8}",
        "configuration", "env steps/s", "ratio", "goal"
    );
    // The batch rows play other episodes than the workload (64 envs from their own starts), so they
    // are compared with each other: both do exactly the same work, on one thread or two.
    let rows = [
        (0, 0, "", ""),
        (1, 0, "of ceiling", ">= 0.9"),
        (2, 2, "", ""),
        (3, 2, "of 1 thread", ">= 1.8"),
        (4, 0, "of ceiling", ""),
    ];
    for (i, base, what, goal) in rows {
        let ratio = med[i] / med[base];
        println!(
            "{:<40} {:>14.0} {:>6.2} {:<11} {:>6}",
            results[i].0, med[i], ratio, what, goal
        );
    }
}
