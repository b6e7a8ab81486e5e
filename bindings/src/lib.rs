//! The Python module `piste._native`: the engine inside the learner's process. The public Python
//! package `piste` is written on top of it; nothing here is meant to be imported directly.

use pyo3::prelude::*;

mod actor;
mod arena;
mod cli;
mod engine;
mod options_actor;
mod errors;
mod playback;
mod shm;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    actor::register(m)?;
    arena::register(m)?;
    cli::register(m)?;
    engine::register(m)?;
    options_actor::register(m)?;
    playback::register(m)?;
    shm::register(m)?;
    m.add("MUJOCO_VERSION", piste_sim::MUJOCO_VERSION)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
