//! Shared test helpers: the shipped sports, seeded random actions.

#![allow(dead_code)]

use std::sync::Arc;

use piste_rules::RuleSet;
use piste_sim::{FENCING_ACTION_SIZE, MatchSpec, SimulateArgs};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

pub fn sport_file(name: &str) -> String {
    format!(
        "{}/../rules/sports/{name}.rules",
        env!("CARGO_MANIFEST_DIR")
    )
}

pub fn rules(name: &str) -> Arc<RuleSet> {
    Arc::new(RuleSet::from_file(sport_file(name)).unwrap_or_else(|d| panic!("{d}")))
}

pub fn spec_with(name: &str, sets: &[(&str, f64)], random_init: f64) -> MatchSpec {
    let rules = rules(name);
    let overrides: Vec<(String, f64)> = sets.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    let params = rules.resolve_params(&overrides).unwrap();
    MatchSpec::new(rules, params, random_init).unwrap()
}

pub fn spec(name: &str) -> MatchSpec {
    spec_with(name, &[], 0.0)
}

/// `piste simulate`'s arguments for a shipped sport, `left` against `right`, with the command's
/// defaults otherwise (one episode, one env, one thread, no start noise, nothing recorded); tests
/// change the fields they need with struct update syntax.
pub fn simulate_args(sport: &str, left: &str, right: &str) -> SimulateArgs {
    SimulateArgs {
        rules: sport_file(sport).into(),
        seed: 0,
        episodes: 1,
        n_envs: 1,
        threads: 1,
        left: left.into(),
        right: right.into(),
        sets: vec![],
        record: None,
        record_count: None,
        random_init: 0.0,
        sample: [false, false],
        drift: None,
        episode_cap: None,
        rules_seed: None,
    }
}

/// A reproducible stream of actions for both fencers.
pub struct Actions(Pcg64Mcg);

impl Actions {
    pub fn new(seed: u64) -> Actions {
        Actions(Pcg64Mcg::seed_from_u64(seed))
    }
    pub fn next(&mut self) -> ([f64; FENCING_ACTION_SIZE], [f64; FENCING_ACTION_SIZE]) {
        let mut l = [0.0; FENCING_ACTION_SIZE];
        let mut r = [0.0; FENCING_ACTION_SIZE];
        for v in l.iter_mut().chain(r.iter_mut()) {
            *v = self.0.random_range(-2.0..=2.0);
        }
        (l, r)
    }
}
