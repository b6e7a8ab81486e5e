//! `make bench`, scaling part: how the batch's cost grows with work. Env steps/s and resident memory
//! per env for 1 to 1024 envs on 1 and 2 threads (random play on both sides, rounds interleaved,
//! medians), the largest batch that fits in 24 GB at the measured memory per env, and the cost of one
//! env step against the number of active contacts.

use std::sync::Arc;
use std::time::Instant;

use piste_rules::RuleSet;
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, MatchSpec, Outputs,
    Player, built_in_policy,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const SIZES: [usize; 6] = [1, 4, 16, 64, 256, 1024];

fn spec() -> MatchSpec {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../rules/sports/foil.rules");
    let rules = RuleSet::from_file(path).unwrap_or_else(|d| panic!("{d}"));
    let params = rules.default_params();
    MatchSpec::new(Arc::new(rules), params, 0.0).expect("foil builds")
}

fn resident_bytes() -> u64 {
    let s = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    s.split_whitespace()
        .nth(1)
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(0)
        * 4096
}

struct Bench {
    b: Batch,
    obs: Vec<f32>,
    fin: Vec<f32>,
    rew: Vec<f32>,
    terms: Vec<f32>,
    te: Vec<u8>,
    tu: Vec<u8>,
    info: Vec<EnvInfo>,
    actions: Vec<f64>,
}

impl Bench {
    fn new(spec: &MatchSpec, n: usize, threads: usize) -> Bench {
        let random = Player::Policy(built_in_policy("random").expect("built in"));
        let b = Batch::new(
            BatchSpec::new(spec.clone(), [random.clone(), random])
                .n_envs(n)
                .threads(threads)
                .auto_reset(true),
        )
        .expect("batch builds");
        let t = b.n_terms();
        let mut x = Bench {
            b,
            obs: vec![0.0; n * 2 * FENCING_OBS_SIZE],
            fin: vec![0.0; n * 2 * FENCING_OBS_SIZE],
            rew: vec![0.0; n * 2],
            terms: vec![0.0; n * 2 * t],
            te: vec![0; n],
            tu: vec![0; n],
            info: vec![EnvInfo::default(); n],
            actions: vec![0.0; n * 2 * FENCING_ACTION_SIZE],
        };
        x.b.reset(1, &mut x.obs).expect("reset");
        x
    }

    fn steps(&mut self, k: usize) -> f64 {
        let n = self.b.n_envs();
        let t = Instant::now();
        for _ in 0..k {
            let mut out = Outputs {
                obs: &mut self.obs,
                rewards: &mut self.rew,
                terminated: &mut self.te,
                truncated: &mut self.tu,
                final_obs: &mut self.fin,
                terms: &mut self.terms,
                info: &mut self.info,
            };
            self.b.step(&mut self.actions, &mut out).expect("step");
        }
        (k * n) as f64 / t.elapsed().as_secs_f64()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (rounds, work) = if quick { (2, 1024) } else { (3, 4096) };
    let spec = spec();
    // Memory: each batch built alone, measured after its first steps (every buffer touched).
    let mut per_env = Vec::new();
    for n in SIZES {
        let before = resident_bytes();
        let mut b = Bench::new(&spec, n, 1);
        b.steps(2);
        per_env.push((resident_bytes().saturating_sub(before)) as f64 / n as f64);
        drop(b);
    }
    let mut benches: Vec<(usize, usize, Bench)> = Vec::new();
    for n in SIZES {
        for threads in [1, 2] {
            benches.push((n, threads, Bench::new(&spec, n, threads)));
        }
    }
    let mut rates = vec![Vec::new(); benches.len()];
    for _ in 0..rounds {
        for (k, (n, _, b)) in benches.iter_mut().enumerate() {
            rates[k].push(b.steps((work / *n).max(2)));
        }
    }
    drop(benches);
    println!(
        "scaling: foil, random play on both sides; median of {rounds} interleaved rounds of ~{work} env steps per config"
    );
    println!(
        "{:>8} {:>16} {:>16} {:>10} {:>18}",
        "n_envs", "1 thread steps/s", "2 threads", "2 / 1", "resident per env"
    );
    for (i, n) in SIZES.iter().enumerate() {
        let (one, two) = (
            median(rates[2 * i].clone()),
            median(rates[2 * i + 1].clone()),
        );
        println!(
            "{n:>8} {one:>16.0} {two:>16.0} {:>9.2}x {:>15.0} kB",
            two / one,
            per_env[i] / 1024.0
        );
    }
    let big = per_env[SIZES.len() - 1];
    println!(
        "largest batch in 24 GB at {:.0} kB per env (measured at 1024 envs): {} envs",
        big / 1024.0,
        (24e9 / big) as u64
    );
    println!();

    // Cost per env step against the contacts active after it, one match, random controls.
    let mut m = Match::new(spec.clone());
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let mut buckets: Vec<Vec<f64>> = vec![Vec::new(); 9];
    for _ in 0..if quick { 3_000 } else { 20_000 } {
        let mut a = [0.0; 2 * FENCING_ACTION_SIZE];
        a.iter_mut().for_each(|v| *v = rng.random_range(-2.0..=2.0));
        let t = Instant::now();
        let done = m
            .step(&a[..FENCING_ACTION_SIZE], &a[FENCING_ACTION_SIZE..])
            .expect("valid actions")
            .terminated();
        let us = t.elapsed().as_secs_f64() * 1e6;
        let ncon = m.arena().data().ffi().ncon.max(0) as usize;
        buckets[ncon.min(8)].push(us);
        if done {
            m.reset_next();
        }
    }
    println!(
        "cost of one env step (5 physics steps, rules included) by active contacts after it; one match, random controls"
    );
    println!("{:>10} {:>10} {:>14}", "contacts", "steps", "median us");
    for (c, v) in buckets.into_iter().enumerate() {
        if !v.is_empty() {
            let label = if c == 8 {
                "8+".to_string()
            } else {
                c.to_string()
            };
            println!("{label:>10} {:>10} {:>14.1}", v.len(), median(v));
        }
    }
}
