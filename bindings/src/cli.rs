//! The command-line subcommands that run in Rust; `piste.cli` parses the arguments and prints.

use std::path::PathBuf;

use pyo3::prelude::*;

type Out = (String, String, i32);

fn out(o: piste_rules::cli::CliOutput) -> Out {
    (o.stdout, o.stderr, o.code)
}

/// `piste rules check FILE`.
#[pyfunction]
fn rules_check(py: Python<'_>, path: PathBuf) -> Out {
    py.detach(|| {
        out(piste_rules::cli::check(
            &path,
            Some(piste_sim::vocabulary()),
        ))
    })
}

/// `piste rules run FILE --events EVENTS.json [--set N=V ...] [--json]`.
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
    py.detach(|| {
        out(piste_rules::cli::run_seeded(
            &path,
            &events,
            &sets,
            json,
            Some(piste_sim::vocabulary()),
            seed,
        ))
    })
}

/// `piste simulate ...`. `record_count` (keyword, default None = every match): only matches
/// k < record_count are recorded into `record`. `sample` (keyword, (left, right)): which sides sample
/// their controls from their policy's distribution.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (rules, seed, episodes, n_envs, threads, left, right, sets, record, json, random_init, *, record_count=None, sample=(false, false)))]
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
) -> Out {
    let sample = [sample.0, sample.1];
    let args = piste_sim::cli::SimulateArgs {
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
        json,
        random_init,
        sample,
    };
    py.detach(|| out(piste_sim::cli::simulate(&args)))
}

/// `piste replay verify FILE [--rules RULES]`.
#[pyfunction]
#[pyo3(signature = (path, rules=None))]
fn replay_verify(py: Python<'_>, path: PathBuf, rules: Option<PathBuf>) -> Out {
    py.detach(|| out(piste_sim::cli::replay_verify(&path, rules.as_deref())))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rules_check, m)?)?;
    m.add_function(wrap_pyfunction!(rules_run, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(replay_verify, m)?)?;
    Ok(())
}
