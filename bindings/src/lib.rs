//! The Python module `piste._native`: the engine inside the learner's process. The public Python
//! package `piste` is written on top of it; nothing here is meant to be imported directly.

use pyo3::prelude::*;

mod actor;
mod arena;
mod cli;
mod engine;
mod errors;
mod infos;
mod opponent;
mod options_actor;
mod params;
mod playback;
mod serve;
mod shm;
mod shm_infos;
mod toml_lines;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    actor::register(m)?;
    arena::register(m)?;
    cli::register(m)?;
    engine::register(m)?;
    opponent::register(m)?;
    options_actor::register(m)?;
    params::register(m)?;
    playback::register(m)?;
    serve::register(m)?;
    shm::register(m)?;
    toml_lines::register(m)?;
    m.add("MUJOCO_VERSION", piste_sim::MUJOCO_VERSION)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    // The outcome vocabulary, from the engine's one classifier: from the left fencer's view (what
    // `simulate` counts) and from one fencer's view (what each step's `info["outcome"]` holds).
    m.add(
        "OUTCOMES",
        piste_sim::Category::ALL.map(|c| c.name()).to_vec(),
    )?;
    m.add("SIDE_OUTCOMES", piste_sim::Category::SIDE_NAMES.to_vec())?;
    m.add("MAX_ENVS", piste_sim::MAX_ENVS)?;
    m.add("MAX_THREADS", piste_sim::MAX_THREADS)?;
    m.add("MAX_EPISODES", piste_sim::MAX_EPISODES)?;
    m.add_function(wrap_pyfunction!(check_batch, m)?)?;
    m.add_function(wrap_pyfunction!(available_bytes, m)?)?;
    Ok(())
}

/// The threads a batch of `n_envs` runs on, or the ConfigError `Batch::new` would raise (bounds and
/// the memory estimate), checked before anything is built.
#[pyfunction]
fn check_batch(n_envs: usize, threads: usize) -> PyResult<usize> {
    piste_sim::check_batch(n_envs, threads).map_err(errors::to_py)
}

/// The bytes the engine considers available to a batch (memory or address-space limit), if known.
#[pyfunction]
fn available_bytes() -> Option<u64> {
    piste_sim::available_bytes().map(|(b, _)| b)
}

/// Per-motor (low, high) control limits as the two lists a Python action space is built from.
fn split_bounds(bounds: &[[f64; 2]]) -> (Vec<f64>, Vec<f64>) {
    bounds.iter().map(|&[lo, hi]| (lo, hi)).unzip()
}
