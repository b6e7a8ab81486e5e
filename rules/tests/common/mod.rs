//! Helpers shared by the referee tests: load a shipped sport, run scripted events, read the outcome.
#![allow(dead_code)]

use std::path::PathBuf;

use piste_rules::{
    Agent, Event, Measure, PointId, Referee, RuleSet, Script, ScriptRun, Verdict, Vocabulary,
};

pub fn sport_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("sports")
        .join(format!("{name}.rules"))
}

/// The engine's vocabulary of its models, as piste-sim derives it from the MJCF (its test
/// `vocabulary::the_rules_crate_s_snapshot_is_this_vocabulary` keeps this snapshot equal to it).
pub fn vocabulary() -> &'static Vocabulary {
    static V: std::sync::OnceLock<Vocabulary> = std::sync::OnceLock::new();
    V.get_or_init(|| {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/models.json");
        let text =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        Vocabulary::from_json(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    })
}

pub fn sport(name: &str) -> RuleSet {
    RuleSet::from_file(sport_path(name))
        .unwrap_or_else(|d| panic!("{name}.rules does not compile:\n{d}"))
}

/// A shipped sport, checked against the engine's vocabulary as `piste rules run` loads it.
pub fn sport_in_vocabulary(name: &str) -> RuleSet {
    RuleSet::from_file_in(sport_path(name), vocabulary())
        .unwrap_or_else(|d| panic!("{name}.rules does not compile:\n{d}"))
}

/// Runs an events file's JSON on `rules` with `--set NAME=VALUE` overrides under `seed`, as `piste
/// rules run` does.
pub fn run_script_json(rules: &RuleSet, events: &str, sets: &[&str], seed: u64) -> ScriptRun {
    let overrides: Vec<(String, f64)> = sets
        .iter()
        .map(|s| piste_rules::parse_set(s).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    let params = rules
        .resolve_params(&overrides)
        .unwrap_or_else(|e| panic!("{e}"));
    let script =
        Script::from_json(rules, events.as_bytes()).unwrap_or_else(|e| panic!("{events}: {e}"));
    piste_rules::run_script(rules, &params, &script, seed)
}

/// The outcome of a scripted run.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub state: String,
    pub winner: Option<&'static str>,
    pub cause: Option<String>,
    pub decided_step: Option<u32>,
    pub end_step: Option<u32>,
    pub rewards: [f64; 2],
    pub score: [u32; 2],
    pub on_guard_steps: Vec<u32>,
    /// Steps at which any match reward was nonzero.
    pub paid_at: Vec<u32>,
    pub last: Verdict,
}

pub fn agent(name: &str) -> Agent {
    match name {
        "left" => Agent::Left,
        "right" => Agent::Right,
        _ => panic!("agent {name}"),
    }
}

/// Runs `events` (step, event, agent) with `sets` overrides until the episode ends (or 20,000 steps).
pub fn run(rules: &RuleSet, sets: &[(&str, f64)], events: &[(u32, &str, &str)]) -> Outcome {
    let overrides: Vec<(String, f64)> = sets.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let params = rules.resolve_params(&overrides).expect("params");
    let mut r = Referee::new(rules, &params);
    let mut on_guard_steps = Vec::new();
    let mut paid_at = Vec::new();
    let mut v = r.verdict();
    while !v.done && v.step < 20_000 {
        let step = v.step + 1;
        let evs: Vec<Event> = events
            .iter()
            .filter(|(s, _, _)| *s == step)
            .map(|(_, e, a)| Event {
                event: rules.event_by_name(e).expect("event"),
                agent: agent(a),
                substep: Event::END_OF_STEP,
            })
            .collect();
        v = r.step(&evs, None);
        if v.on_guard {
            on_guard_steps.push(step);
        }
        if v.match_reward != [0.0, 0.0] {
            paid_at.push(step);
        }
    }
    Outcome {
        state: rules.state_name(v.state).to_string(),
        winner: v
            .winner
            .map(|a| if a == Agent::Left { "left" } else { "right" }),
        cause: v.cause.map(|c| rules.cause_name(c).to_string()),
        decided_step: v.decided_step,
        end_step: v.end_step,
        rewards: v.match_reward,
        score: v.score,
        on_guard_steps,
        paid_at,
        last: v,
    }
}

/// A measurement with fixed points per fencer and fixed actions.
#[derive(Debug, Clone)]
pub struct FixedMeasure {
    pub points: [Vec<[f64; 3]>; 2],
    pub actions: [Vec<f64>; 2],
}

impl FixedMeasure {
    pub fn new(rules: &RuleSet) -> FixedMeasure {
        let n = rules.points().len();
        FixedMeasure {
            points: [vec![[0.0; 3]; n], vec![[0.0; 3]; n]],
            actions: [vec![0.0; 10], vec![0.0; 10]],
        }
    }

    pub fn set(&mut self, rules: &RuleSet, owner: Agent, name: &str, p: [f64; 3]) {
        let i = rules
            .points()
            .iter()
            .position(|x| x == name)
            .unwrap_or_else(|| panic!("point {name}"));
        self.points[owner.index()][i] = p;
    }
}

impl Measure for FixedMeasure {
    fn point(&self, owner: Agent, p: PointId) -> [f64; 3] {
        self.points[owner.index()][usize::from(p.0)]
    }
    fn action(&self, agent: Agent) -> &[f64] {
        &self.actions[agent.index()]
    }
}
