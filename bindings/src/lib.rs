//! The Python module `piste._native`: the engine inside the learner's process. The public Python
//! package `piste` is written on top of it; nothing here is meant to be imported directly.

use pyo3::prelude::*;

mod actor;
mod arena;
mod cli;
mod engine;
mod errors;
mod opponent;
mod playback;
mod serve;
mod shm;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    actor::register(m)?;
    arena::register(m)?;
    cli::register(m)?;
    engine::register(m)?;
    opponent::register(m)?;
    playback::register(m)?;
    serve::register(m)?;
    shm::register(m)?;
    m.add("MUJOCO_VERSION", piste_sim::MUJOCO_VERSION)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    // The outcome vocabulary, from the engine's one classifier: from the left fencer's view (what
    // `simulate` counts) and from one fencer's view (what each step's `info["outcome"]` holds).
    m.add("OUTCOMES", piste_sim::tally::Category::ALL.map(|c| c.name()).to_vec())?;
    m.add("SIDE_OUTCOMES", piste_sim::tally::Category::SIDE_NAMES.to_vec())?;
    Ok(())
}
