//! `piste._native.options_actor_run`: the engine's own evaluation of an options (DAC) actor file on a
//! sequence of observations, carrying the option from step to step as the engine does per env, so
//! Python can check it against `DAC.predict` step by step, options included.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use piste_sim::OptionsPolicy;
use pyo3::prelude::*;

use crate::errors::{raise, to_py};

/// The actions (T, act_dim) and the option in force at each step (T,).
type ActionsAndOptions<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<i64>>);

/// Steps the options actor at `path` through `obs` (T, obs_dim) float32, one env's consecutive steps;
/// `episode_starts` (T,) bool clears the option before a step (as an episode start does in the engine).
/// Sampling files draw from the policy stream of episode 0 of (`seed`, env 0). Returns the (T, act_dim)
/// float64 actions and the (T,) options played.
#[pyfunction]
#[pyo3(signature = (path, obs, episode_starts, seed = 0))]
fn options_actor_run<'py>(
    py: Python<'py>,
    path: PathBuf,
    obs: &Bound<'py, PyAny>,
    episode_starts: &Bound<'py, PyAny>,
    seed: u64,
) -> PyResult<ActionsAndOptions<'py>> {
    let policy = OptionsPolicy::load(&path).map_err(to_py)?;
    let (no, na) = (policy.actor().obs_dim, policy.actor().act_dim);
    let obs: PyReadonlyArray2<'py, f32> = obs.extract().map_err(|_| {
        raise(
            "ActionError",
            format!("observations must be a float32 array of shape (T, {no})"),
        )
    })?;
    let starts: PyReadonlyArray1<'py, bool> = episode_starts.extract().map_err(|_| {
        raise(
            "ActionError",
            "episode_starts must be a bool array of shape (T,)".to_string(),
        )
    })?;
    let (view, starts) = (obs.as_array(), starts.as_array());
    if view.ncols() != no || starts.len() != view.nrows() {
        return Err(raise(
            "ActionError",
            format!(
                "observations must be (T, {no}) and episode_starts (T,); got {:?} and {:?}",
                view.shape(),
                starts.shape()
            ),
        ));
    }
    let n = view.nrows();
    let mut rng = piste_sim::episode_rng(seed, 0, 0, piste_sim::RngStream::RightPolicy);
    let mut state = None;
    let (mut out, mut options) = (vec![0.0f64; n * na], vec![0i64; n]);
    let mut row = vec![0.0f32; no];
    for (t, (o, a)) in view
        .rows()
        .into_iter()
        .zip(out.chunks_exact_mut(na))
        .enumerate()
    {
        if starts[t] {
            state = None;
        }
        row.iter_mut().zip(o.iter()).for_each(|(r, v)| *r = *v);
        policy.actor().step(&row, &mut rng, &mut state, a);
        options[t] = i64::from(state.unwrap_or(0));
    }
    let arr = numpy::ndarray::Array2::from_shape_vec((n, na), out).expect("sized n x act_dim");
    Ok((
        PyArray2::from_owned_array(py, arr),
        PyArray1::from_vec(py, options),
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(options_actor_run, m)?)?;
    Ok(())
}
