//! The command-line subcommands that run in Rust; `piste.cli` parses the arguments and prints.

use std::fmt::Write as _;
use std::path::PathBuf;

use pyo3::prelude::*;

use crate::errors::raise;

/// What a command prints on standard output and standard error, and its exit code.
type Out = (String, String, i32);

/// `piste rules check FILE`: the summary (and any warnings on standard error), exit 0; or every
/// diagnostic, exit 1.
#[pyfunction]
fn rules_check(py: Python<'_>, path: PathBuf) -> Out {
    py.detach(
        || match piste_rules::check(&path, Some(piste_sim::vocabulary())) {
            Ok(report) => {
                let warnings = if report.warnings.warnings.is_empty() {
                    String::new()
                } else {
                    report.warnings.to_string()
                };
                (report.summary(), warnings, 0)
            }
            Err(diagnostics) => (String::new(), diagnostics.to_string(), 1),
        },
    )
}

/// `piste rules run FILE --events EVENTS.json [--set N=V ...] [--json] [--seed SEED]`: the end of
/// the run as text or one JSON object, exit 0; exit 1 when the rule file has errors, 2 for a bad
/// `--set`, an unknown parameter, or an unreadable or malformed events file.
#[pyfunction]
#[pyo3(signature = (path, events, sets, json, seed = 0))]
fn rules_run(
    py: Python<'_>,
    path: PathBuf,
    events: PathBuf,
    sets: Vec<String>,
    json: bool,
    seed: u64,
) -> Out {
    use piste_rules::ScriptError;
    let vocab = piste_sim::vocabulary();
    py.detach(
        || match piste_rules::run_script_file(&path, &events, &sets, Some(vocab), seed) {
            Ok(run) if json => match serde_json::to_string(&run) {
                Ok(text) => (text + "\n", String::new(), 0),
                Err(e) => fail(e, 1),
            },
            Ok(run) => (run.to_string(), String::new(), 0),
            Err(ScriptError::Rules(diagnostics)) => (String::new(), diagnostics.to_string(), 1),
            Err(e) => (String::new(), format!("error: {e}\n"), 2),
        },
    )
}

/// A failed command's text: one `error: ` prefix (rule-file diagnostics already begin with one).
fn fail(message: impl std::fmt::Display, code: i32) -> Out {
    let message = message.to_string();
    let body = message
        .strip_prefix("error: ")
        .unwrap_or(&message)
        .trim_end();
    (String::new(), format!("error: {body}\n"), code)
}

#[allow(clippy::too_many_arguments)]
fn simulate_args(
    rules: PathBuf,
    seed: u64,
    episodes: u64,
    n_envs: usize,
    threads: usize,
    left: String,
    right: String,
    sets: Vec<String>,
    record: Option<PathBuf>,
    random_init: f64,
    record_count: Option<u64>,
    sample: (bool, bool),
) -> piste_sim::SimulateArgs {
    piste_sim::SimulateArgs {
        rules,
        seed,
        episodes,
        n_envs,
        threads,
        left,
        right,
        sets,
        record,
        record_count,
        random_init,
        sample: [sample.0, sample.1],
        drift: None,
        episode_cap: None,
        rules_seed: None,
    }
}

/// `piste simulate`'s standard error: the rule file's contact warnings with their lines (as `rules
/// check` says them), else the model binding's own, then why a side asked to sample does not.
fn simulation_warnings(s: &piste_sim::Simulation) -> String {
    let mut out = if s.rule_warnings.warnings.is_empty() {
        s.binding_warnings
            .iter()
            .map(|w| format!("warning: {w}\n"))
            .collect()
    } else {
        s.rule_warnings.to_string()
    };
    for n in &s.mode_notes {
        let _ = writeln!(out, "note: {n}");
    }
    out
}

/// The outcome counts, one row per category with count and share, then the mean episode length.
fn tally_table(t: &piste_sim::Tally, possible: &[&str]) -> String {
    use piste_sim::Category;
    let n = t.episodes().max(1) as f64;
    let mut s = format!("{:<15} {:>8} {:>8}\n", "outcome", "count", "share");
    for c in Category::ALL {
        // A row for what the sport can give (sumo has no fouls), and for whatever else occurred.
        if !possible.contains(&c.name()) && t.count(c) == 0 {
            continue;
        }
        // The text table reads as `piste eval`'s does (`foul by left`); the JSON keeps the names.
        let _ = writeln!(
            s,
            "{:<15} {:>8} {:>7.1}%",
            c.name().replace('_', " "),
            t.count(c),
            100.0 * t.count(c) as f64 / n
        );
    }
    let _ = writeln!(s, "{:<15} {:>8.1} steps", "mean length", t.mean_length());
    s
}

/// "s" after a noun counted `n` times, unless `n` is 1 ("1 episode", "2 episodes").
fn plural_s(n: u64) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// `piste simulate`'s table: the outcomes from left's view.
fn simulation_table(s: &piste_sim::Simulation) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} episode{} of {} (seed {}), {} (left) against {} (right), from left's view:",
        s.episodes,
        plural_s(s.episodes),
        s.rules.display(),
        s.seed,
        s.left,
        s.right
    );
    out.push_str(&tally_table(&s.tally, &s.possible));
    let _ = writeln!(
        out,
        "distinct matches: {} of {} episode{} (distinct final states)",
        s.distinct_matches,
        s.episodes,
        plural_s(s.episodes)
    );
    let _ = writeln!(
        out,
        "actions: left {}, right {}",
        shown_mode(&s.left, s.modes.left),
        shown_mode(&s.right, s.modes.right)
    );
    out
}

/// A side's mode as the table says it: the built-in `random` player draws its actions (seeded), so it
/// is not called deterministic, whatever its mode (it has no policy to sample from). As Python's
/// `piste.evaluation.shown_mode`.
fn shown_mode(player: &str, mode: &str) -> String {
    if player == "random" {
        "random (seeded)".into()
    } else {
        mode.into()
    }
}

/// `piste simulate ...`. `record_count` (keyword, default None = every match): only matches
/// k < record_count are recorded into `record`. `sample` (keyword, (left, right)): which sides sample
/// their controls from their policy's distribution.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (rules, seed, episodes, n_envs, threads, left, right, sets, record, json, random_init, *, record_count=None, sample=(false, false), rules_seed=None))]
fn simulate(
    py: Python<'_>,
    rules: PathBuf,
    seed: u64,
    episodes: u64,
    n_envs: usize,
    threads: usize,
    left: String,
    right: String,
    sets: Vec<String>,
    record: Option<PathBuf>,
    json: bool,
    random_init: f64,
    record_count: Option<u64>,
    sample: (bool, bool),
    rules_seed: Option<u64>,
) -> Out {
    let mut args = simulate_args(
        rules,
        seed,
        episodes,
        n_envs,
        threads,
        left,
        right,
        sets,
        record,
        random_init,
        record_count,
        sample,
    );
    args.rules_seed = rules_seed;
    py.detach(|| match piste_sim::simulate(&args) {
        Ok(s) => {
            let stdout = if json {
                match serde_json::to_string(&s) {
                    Ok(text) => text + "\n",
                    Err(e) => return fail(e, 1),
                }
            } else {
                simulation_table(&s)
            };
            (stdout, simulation_warnings(&s), 0)
        }
        Err(e) => fail(e, 1),
    })
}

/// Seeded matches as the Python library asks for them (keywords in, `piste simulate --json`'s
/// object out as a dict); what goes wrong raises the `piste.errors` class of its kind.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (*, rules, seed, episodes, n_envs, threads, left, right, sets, random_init, record=None, record_count=None, sample=(false, false), drift=None, episode_cap=None, rules_seed=None))]
fn simulate_matches<'py>(
    py: Python<'py>,
    rules: PathBuf,
    seed: u64,
    episodes: u64,
    n_envs: usize,
    threads: usize,
    left: String,
    right: String,
    sets: Vec<String>,
    random_init: f64,
    record: Option<PathBuf>,
    record_count: Option<u64>,
    sample: (bool, bool),
    drift: Option<(f64, f64, u64)>,
    episode_cap: Option<u32>,
    rules_seed: Option<u64>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut args = simulate_args(
        rules,
        seed,
        episodes,
        n_envs,
        threads,
        left,
        right,
        sets,
        record,
        random_init,
        record_count,
        sample,
    );
    args.drift = drift.map(|(qpos, qvel, after_steps)| piste_sim::Drift {
        qpos,
        qvel,
        after_steps,
    });
    args.episode_cap = episode_cap;
    args.rules_seed = rules_seed;
    let text = py
        .detach(|| piste_sim::simulate(&args).map(|s| serde_json::to_string(&s)))
        .map_err(simulate_error)?
        .map_err(|e| raise("PisteError", e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The `piste.errors` class a failed simulation raises: an engine error raises what it raises
/// anywhere, a bad rule file `RulesError`, an argument `ConfigError`.
fn simulate_error(e: piste_sim::SimulateError) -> PyErr {
    use piste_sim::SimulateError as E;
    let kind = match &e {
        E::Sim(s) | E::Player { source: s, .. } => crate::errors::kind(s),
        E::Rules(_) => "RulesError",
        E::RecordFolder { .. } => "PisteIOError",
        E::NoEpisodes
        | E::TooManyEpisodes { .. }
        | E::NoRecordCount
        | E::RecordCountWithoutFolder
        | E::RecordWithDrift => "ConfigError",
    };
    raise(kind, e.to_string())
}

/// `piste replay verify FILE [--rules RULES]`: exit 0 identical, 1 differs, 2 cannot verify.
#[pyfunction]
#[pyo3(signature = (path, rules=None))]
fn replay_verify(py: Python<'_>, path: PathBuf, rules: Option<PathBuf>) -> Out {
    use piste_sim::Verification;
    py.detach(|| match piste_sim::verify_file(&path, rules.as_deref()) {
        Ok((Verification::Identical { steps }, _)) => (
            format!(
                "identical ({steps} step{} re-simulated)\n",
                plural_s(steps as u64)
            ),
            String::new(),
            0,
        ),
        Ok((
            Verification::Differs {
                step,
                expected,
                got,
            },
            _,
        )) => (
            format!(
                "differs at step {step}: recorded state hash {expected:016x}, re-simulated {got:016x}\n"
            ),
            String::new(),
            1,
        ),
        Err(e) => fail(e, 2),
    })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rules_check, m)?)?;
    m.add_function(wrap_pyfunction!(rules_run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_matches, m)?)?;
    m.add_function(wrap_pyfunction!(replay_verify, m)?)?;
    Ok(())
}
