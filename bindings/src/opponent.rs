//! `piste._native.check_opponent`: the engine's own verdict on an opponent's name, so the Python
//! side refuses an unknown opponent with the engine's one message before any engine is built.

use pyo3::prelude::*;

use crate::errors::to_py;

/// Resolves `name` as the engine would (a built-in opponent, or an actor file, which is loaded and
/// checked); raises the engine's error (ConfigError, CheckpointError, PisteIOError) if it cannot.
#[pyfunction]
fn check_opponent(py: Python<'_>, name: String) -> PyResult<()> {
    py.detach(|| piste_sim::resolve_policy(&name).map(|_| ()))
        .map_err(to_py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(check_opponent, m)?)?;
    Ok(())
}
