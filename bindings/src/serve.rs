//! `piste._native.serve`: the engine server (crate piste-ipc) run in this process until it stops.
//! `piste serve`, the `piste-engine` command and `python -m piste.serve` all come here, so an
//! installed wheel serves with the same Rust code as the repository, with no binary of its own to
//! find. The options are declared once, by `piste.serve`'s argument parser; this takes them typed.

use std::io::Write as _;
use std::path::PathBuf;

use piste_ipc::{OnLearnerDeath, Server, ServerArgs};
use pyo3::prelude::*;

use crate::errors::raise;

/// Serves until a signal (status 0), an attach timeout (3) or a learner's death with
/// `on_learner_death="exit"` (4); returns that exit status. A setup error (bad rules, a name in use)
/// raises ConfigError or RulesError, as connecting to it would. The engine's messages go to stderr. The GIL is released while
/// serving; SIGINT and SIGTERM are taken by iceoryx2's handler, which stops the server cleanly.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
#[pyo3(signature = (*, rules, name, n_envs=1, threads=1, seed=0, left="learner".to_string(),
                    right="stationary".to_string(), sets=Vec::new(), random_init=0.0,
                    max_episode_steps=None, attach_timeout=60.0, on_learner_death="wait",
                    record=None, record_count=1, rules_seed=None))]
fn serve(
    py: Python<'_>,
    rules: PathBuf,
    name: String,
    n_envs: usize,
    threads: usize,
    seed: u64,
    left: String,
    right: String,
    sets: Vec<String>,
    random_init: f64,
    max_episode_steps: Option<u32>,
    attach_timeout: f64,
    on_learner_death: &str,
    record: Option<PathBuf>,
    record_count: usize,
    rules_seed: Option<u64>,
) -> PyResult<i32> {
    let attach_timeout = crate::errors::timeout("attach_timeout", attach_timeout)?;
    if !(random_init.is_finite() && (0.0..=piste_sim::MAX_RANDOM_INIT).contains(&random_init)) {
        return Err(raise(
            "ConfigError",
            format!(
                "random_init must be a number from 0 to {}, not {random_init}",
                piste_sim::MAX_RANDOM_INIT
            ),
        ));
    }
    let on_learner_death = match on_learner_death {
        "wait" => OnLearnerDeath::Wait,
        "exit" => OnLearnerDeath::Exit,
        other => {
            return Err(raise(
                "ConfigError",
                format!("on_learner_death is \"wait\" or \"exit\", not {other:?}"),
            ));
        }
    };
    let args = ServerArgs {
        rules,
        n_envs,
        threads,
        name: name.clone(),
        seed,
        players: [left, right],
        sets,
        random_init,
        max_episode_steps,
        attach_timeout,
        on_learner_death,
        record: record.map(|dir| (dir, record_count)),
        rules_seed,
    };
    let outcome = py.detach(move || {
        let log = Box::new(|s: &str| {
            let mut e = std::io::stderr().lock();
            let _ = writeln!(e, "{s}");
        });
        let outcome = Server::new(args, log).and_then(|mut s| s.run());
        // The server and its node are dropped by now; iceoryx2 has removed their files.
        piste_ipc::names::remove_global_segment_if_unused(&name);
        outcome
    });
    match outcome {
        Ok(stop) => Ok(stop.exit_code()),
        Err(e) => Err(crate::shm::to_py(e)),
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(serve, m)?)?;
    Ok(())
}
