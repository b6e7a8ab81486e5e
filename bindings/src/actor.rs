//! `piste._native.actor_act` and `actor_info`: the engine's own evaluation of an actor file (a
//! checkpoint opponent, see docs/checkpoints.md) on given observations, so Python can check it
//! against stable-baselines3's `predict` and inspect a file without stepping a match.

use std::path::PathBuf;

use numpy::{PyArray2, PyReadonlyArray2};
use piste_sim::ActorPolicy;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{raise, to_py};

/// `obs` as a read-only (N, size) float32 array (size: the actor's observation size), or an
/// ActionError saying what it is instead.
fn observations<'py>(obs: &Bound<'py, PyAny>, size: usize) -> PyResult<PyReadonlyArray2<'py, f32>> {
    let arr: PyReadonlyArray2<'py, f32> = obs.extract().map_err(|_| {
        let dtype = obs
            .getattr("dtype")
            .map(|d| d.to_string())
            .unwrap_or_else(|_| obs.get_type().to_string());
        raise(
            "ActionError",
            format!("observations must be a float32 array of shape (N, {size}); got {dtype}"),
        )
    })?;
    let shape = arr.as_array().shape().to_vec();
    if shape[1] != size {
        return Err(raise(
            "ActionError",
            format!("observations must have shape (N, {size}); got {shape:?}"),
        ));
    }
    Ok(arr)
}

/// The actions the engine's opponent loaded from `path` takes for each row of `obs` (N, obs_dim)
/// float32: an (N, act_dim) float64 array, the file's own sizes (fencing's: 60 and 10). Loads the
/// file afresh, with every check the engine makes.
#[pyfunction]
fn actor_act<'py>(
    py: Python<'py>,
    path: PathBuf,
    obs: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let policy = ActorPolicy::load(&path).map_err(to_py)?;
    let (no, na) = (policy.actor().obs_dim, policy.actor().act_dim);
    let obs = observations(obs, no)?;
    let view = obs.as_array();
    let n = view.nrows();
    let mut out = vec![0.0f64; n * na];
    let mut row = vec![0.0f32; no];
    for (i, o) in view.rows().into_iter().zip(out.chunks_exact_mut(na)) {
        row.iter_mut().zip(i.iter()).for_each(|(r, v)| *r = *v);
        policy.actor().forward(&row, o);
    }
    let arr = numpy::ndarray::Array2::from_shape_vec((n, na), out).expect("sized n x act_dim");
    Ok(PyArray2::from_owned_array(py, arr))
}

/// Two (N, 10) arrays: the sampled actions and the draws they used.
type ArrayPair<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

/// Sampled actions for each row of `obs` (N, 60) float32, row k drawing from the stream a sampled
/// player of match k has on the left in an evaluation of seed `seed` (episode 0): a pair of (N, 10)
/// float64 arrays, the actions and the standard normal draws they used. Raises ConfigError naming why
/// a file cannot sample (no action distribution).
#[pyfunction]
fn actor_sample<'py>(
    py: Python<'py>,
    path: PathBuf,
    obs: &Bound<'py, PyAny>,
    seed: u64,
) -> PyResult<ArrayPair<'py>> {
    use piste_sim::Policy as _;
    use piste_sim::{RngStream, episode_rng};
    let (policy, why) = ActorPolicy::load_sampled(&path).map_err(to_py)?;
    if let Some(why) = why {
        return Err(raise("ConfigError", format!("{}: {why}", path.display())));
    }
    let (no, na) = (policy.actor().obs_dim, policy.actor().act_dim);
    let obs = observations(obs, no)?;
    let view = obs.as_array();
    let n = view.nrows();
    let (mut out, mut eps) = (vec![0.0f64; n * na], vec![0.0f64; n * na]);
    let mut row = vec![0.0f32; no];
    for (k, ((i, o), e)) in view
        .rows()
        .into_iter()
        .zip(out.chunks_exact_mut(na))
        .zip(eps.chunks_exact_mut(na))
        .enumerate()
    {
        row.iter_mut().zip(i.iter()).for_each(|(r, v)| *r = *v);
        // The draws are taken from a copy of the stream the policy is given, so they can be returned.
        let mut rng = episode_rng(seed, k as u64, 0, RngStream::LeftPolicy);
        piste_sim::standard_normals(&mut rng.clone(), e);
        policy.act(&row, &mut rng, o);
    }
    let arr = |v| numpy::ndarray::Array2::from_shape_vec((n, na), v).expect("sized n x act_dim");
    Ok((
        PyArray2::from_owned_array(py, arr(out)),
        PyArray2::from_owned_array(py, arr(eps)),
    ))
}

/// An actor file's (network or options file) observation and action sizes, with every check the
/// engine makes when it loads one.
#[pyfunction]
fn actor_sizes(path: PathBuf) -> PyResult<(usize, usize)> {
    let name = path.to_string_lossy().into_owned();
    let not_a_file = || {
        raise(
            "CheckpointError",
            format!("{name}: not an actor file (it names a built-in opponent)"),
        )
    };
    if piste_sim::built_in_policy(&name).is_some() {
        return Err(not_a_file());
    }
    let policy = piste_sim::resolve_policy(&name).map_err(to_py)?;
    policy.sizes().ok_or_else(not_a_file)
}

/// What an actor file declares: its name as an opponent, sizes, layer kinds, output mode and the
/// provenance metadata (a dict parsed from its JSON block).
#[pyfunction]
fn actor_info<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    use piste_sim::Policy as _;
    let policy = ActorPolicy::load(&path).map_err(to_py)?;
    let a = policy.actor();
    let d = PyDict::new(py);
    d.set_item("name", policy.name())?;
    d.set_item("obs_dim", a.obs_dim)?;
    d.set_item("act_dim", a.act_dim)?;
    let layers: Vec<String> = a
        .ops
        .iter()
        .map(|op| match op {
            piste_sim::Op::Dense { weights, .. } => {
                format!("dense {}x{}", weights.ncols(), weights.nrows())
            }
            other => format!("{other:?}").to_lowercase(),
        })
        .collect();
    d.set_item("layers", layers)?;
    d.set_item("output", format!("{:?}", a.output).to_lowercase())?;
    d.set_item("version", a.version)?;
    d.set_item("distribution", a.distribution.name())?;
    d.set_item("low", a.low.clone())?;
    d.set_item("high", a.high.clone())?;
    let json = py.import("json")?;
    d.set_item(
        "metadata",
        json.call_method1("loads", (a.metadata_json(),))?,
    )?;
    Ok(d)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(actor_act, m)?)?;
    m.add_function(wrap_pyfunction!(actor_info, m)?)?;
    m.add_function(wrap_pyfunction!(actor_sizes, m)?)?;
    m.add_function(wrap_pyfunction!(actor_sample, m)?)?;
    m.add("ACTOR_SUFFIX", piste_sim::ACTOR_SUFFIX)?;
    m.add("ACTOR_FORMAT_VERSION", piste_sim::ACTOR_FORMAT_VERSION)?;
    Ok(())
}
