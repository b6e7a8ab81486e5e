//! `piste._native.ShmClient`: a learner attached to a `piste-engine` process through iceoryx2
//! shared memory (crate piste-ipc). Results are numpy views of the received samples themselves
//! (read-only: the engine's memory), kept alive by the client's ring: the arrays of step t stay
//! valid and unchanged until step t + ring is received. Actions are written straight into a loaned
//! sample. The GIL is released while waiting.
//!
//! The views read the reply segment through the learner's own second mapping of it
//! (`piste_ipc::pages`), which is their base object, not the client: `close()` releases every
//! iceoryx2 resource at once, and arrays that outlive it keep the results they showed.

use std::sync::Arc;
use std::time::Duration;

use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use piste_ipc::pages::SharedPages;
use piste_ipc::{Client, ErrorCode, IpcError, Side};
use piste_sim::EnvInfo;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::raise;
use crate::shm_infos::{ShmInfoDicts, ShmStep};

/// Maps a transport error to the Python exception of its kind (the server's setup errors too): an
/// engine error, an opponent's included, raises what it raises in process.
pub(crate) fn to_py(e: IpcError) -> PyErr {
    let kind = match &e {
        IpcError::Sim(source) | IpcError::Opponent { source, .. } => crate::errors::kind(source),
        IpcError::EngineGone { .. } | IpcError::NoEngine { .. } => "EngineGone",
        IpcError::Refused {
            code: ErrorCode::PeerGone,
            ..
        } => "PeerGone",
        IpcError::Refused {
            code: ErrorCode::Action | ErrorCode::Malformed | ErrorCode::Sequence,
            ..
        } => "ActionError",
        IpcError::Refused { .. } | IpcError::Config(_) | IpcError::Name { .. } => "ConfigError",
        IpcError::Rules(_) => "RulesError",
        IpcError::Iceoryx { .. }
        | IpcError::Meta(_)
        | IpcError::Version { .. }
        | IpcError::Layout { .. }
        | IpcError::NodeId(_)
        | IpcError::ShortSample { .. } => "PisteError",
    };
    raise(kind, e.to_string())
}

/// The client moves into `Python::detach` and back on the same thread: the closure runs
/// synchronously on the calling thread, so no other thread ever touches it.
struct OnThisThread<T>(T);
// SAFETY: see the type's comment; the value never leaves the thread that owns it.
unsafe impl<T> Send for OnThisThread<T> {}

fn secs(t: Option<f64>) -> PyResult<Option<Duration>> {
    t.map(|s| crate::errors::timeout("a timeout", s))
        .transpose()
}

/// The base object of result views: the learner's mapping of the reply segment, alive while a view is.
#[pyclass(module = "piste._native", frozen)]
pub struct ShmPages {
    _pages: Arc<SharedPages>,
}

#[pyclass(module = "piste._native", unsendable)]
pub struct ShmClient {
    /// None once closed.
    c: Option<Client>,
    meta_json: String,
    n: usize,
    /// The served sport's observation and action sizes, from the meta (kept past `close`).
    obs_size: usize,
    action_size: usize,
    /// The served sport's control limits per motor, (lows, highs), from the meta.
    action_bounds: (Vec<f64>, Vec<f64>),
    /// Whether the latest results are a step's (rewards, flags and infos meaningful).
    stepped: bool,
    /// The infos' strings and template, made on first use.
    dicts: Option<ShmInfoDicts>,
}

#[pymethods]
impl ShmClient {
    #[new]
    #[pyo3(signature = (name, side, timeout=10.0, ring=3))]
    fn new(
        py: Python<'_>,
        name: &str,
        side: &str,
        timeout: f64,
        ring: usize,
    ) -> PyResult<ShmClient> {
        let side = Side::parse(side).map_err(to_py)?;
        let t = secs(Some(timeout))?.unwrap_or_default();
        let name = name.to_string();
        let c = py
            .detach(move || Client::connect(&name, side, t, ring).map(OnThisThread))
            .map_err(to_py)?
            .0;
        let n = c.meta().n_envs;
        let (obs_size, action_size) = (c.layout().obs_size, c.layout().action_size);
        let action_bounds = (c.meta().action_low.clone(), c.meta().action_high.clone());
        let meta_json = serde_json_string(c.meta());
        Ok(ShmClient {
            c: Some(c),
            meta_json,
            n,
            obs_size,
            action_size,
            action_bounds,
            stepped: false,
            dicts: None,
        })
    }

    #[getter]
    fn n_envs(&self) -> usize {
        self.n
    }

    /// Values in one observation: the served sport's (fencing: 60), from the engine's meta.
    #[getter]
    fn obs_size(&self) -> usize {
        self.obs_size
    }

    /// Values in one action: the served sport's (fencing: 10), from the engine's meta.
    #[getter]
    fn action_size(&self) -> usize {
        self.action_size
    }

    /// One action's control limits per motor, (lows, highs): the served sport's (fencing: -2 and 2
    /// each), from the engine's meta.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.action_bounds.clone()
    }

    /// The engine's description as JSON (sizes, names, players, the payload layout).
    #[getter]
    fn meta_json(&self) -> String {
        self.meta_json.clone()
    }

    /// Nanoseconds the engine spent stepping the batch for the latest results (0 after a reset).
    #[getter]
    fn last_engine_ns(&self) -> u32 {
        self.c
            .as_ref()
            .and_then(Client::latest)
            .map_or(0, |s| s.user_header().engine_ns)
    }

    /// The engine's step counter as of the last reply.
    #[getter]
    fn step_count(&self) -> PyResult<u64> {
        Ok(self.open()?.step())
    }

    #[pyo3(signature = (seed=None, timeout=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>, timeout: Option<f64>) -> PyResult<()> {
        let t = secs(timeout)?;
        let c = OnThisThread(self.open_mut()?);
        py.detach(move || {
            let c = c;
            c.0.reset(seed, t).map(|_| ())
        })
        .map_err(to_py)?;
        self.stepped = false;
        Ok(())
    }

    /// Writes (n_envs, action_size) float32 or float64 actions into a loaned sample and sends it; returns
    /// the request number to pass to `step_recv`.
    fn step_send(&mut self, actions: &Bound<'_, PyAny>) -> PyResult<u64> {
        let n = self.n;
        let na = self.action_size;
        let shape_err = |what: String| {
            raise(
                "ActionError",
                format!(
                    "actions must be a float32 or float64 array of shape ({n}, {na}); got {what}"
                ),
            )
        };
        if let Ok(a) = actions.extract::<PyReadonlyArray2<'_, f64>>() {
            let a = a.as_array();
            if a.shape() != [n, na] {
                return Err(shape_err(format!("shape {:?}", a.shape())));
            }
            return self
                .open_mut()?
                .send_step(|dst| fill(dst, &a))
                .map_err(to_py);
        }
        if let Ok(a) = actions.extract::<PyReadonlyArray2<'_, f32>>() {
            let a = a.as_array();
            if a.shape() != [n, na] {
                return Err(shape_err(format!("shape {:?}", a.shape())));
            }
            return self
                .open_mut()?
                .send_step(|dst| fill(dst, &a))
                .map_err(to_py);
        }
        let dtype = actions
            .getattr("dtype")
            .map(|d| d.to_string())
            .unwrap_or_else(|_| actions.get_type().to_string());
        let shape = actions
            .getattr("shape")
            .map(|d| d.to_string())
            .unwrap_or_default();
        Err(shape_err(format!("{dtype} {shape}")))
    }

    #[pyo3(signature = (request, timeout=None))]
    fn step_recv(&mut self, py: Python<'_>, request: u64, timeout: Option<f64>) -> PyResult<()> {
        let t = secs(timeout)?;
        let c = OnThisThread(self.open_mut()?);
        py.detach(move || {
            let c = c;
            c.0.wait_step(request, t).map(|_| ())
        })
        .map_err(to_py)?;
        self.stepped = true;
        Ok(())
    }

    /// Read-only views of the latest results, in this learner's frame: obs (n, obs_size),
    /// final_obs (n, obs_size), rewards (n,), terms (n, n_terms) float32; terminated, truncated (n,) uint8.
    fn views<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.open()?;
        let l = *c.layout();
        let (base, pages) = c
            .latest_view()
            .ok_or_else(|| raise("ConfigError", "call reset() first".into()))?;
        let (n, t) = (l.n_envs, l.n_terms);
        let owner = Bound::new(py, ShmPages { _pages: pages })?.into_any();
        let d = PyDict::new(py);
        let kw = PyDict::new(py);
        kw.set_item("write", false)?;
        // SAFETY: the sample is `l.size` bytes (checked when received), 8-aligned, with 8-aligned
        // sections (ResultLayout), seen through the learner's own mapping of the segment at the same
        // page offset (so as aligned). That mapping is each array's base object and lives as long as
        // they do; its contents change only once `ring` further results have been received, as
        // documented, and never after the client is closed (`SharedPages::keep_private`).
        unsafe {
            let f2 = |off: usize, m: usize| {
                ArrayView2::from_shape_ptr((n, m), base.add(off).cast::<f32>())
            };
            let arrays: [(&str, Bound<'py, PyAny>); 6] = [
                (
                    "obs",
                    PyArray2::borrow_from_array(&f2(l.obs, l.obs_size), owner.clone()).into_any(),
                ),
                (
                    "final_obs",
                    PyArray2::borrow_from_array(&f2(l.final_obs, l.obs_size), owner.clone())
                        .into_any(),
                ),
                (
                    "terms",
                    PyArray2::borrow_from_array(&f2(l.terms, t), owner.clone()).into_any(),
                ),
                (
                    "rewards",
                    PyArray1::borrow_from_array(
                        &ArrayView1::from_shape_ptr(n, base.add(l.rewards).cast::<f32>()),
                        owner.clone(),
                    )
                    .into_any(),
                ),
                (
                    "terminated",
                    PyArray1::borrow_from_array(
                        &ArrayView1::from_shape_ptr(n, base.add(l.terminated)),
                        owner.clone(),
                    )
                    .into_any(),
                ),
                (
                    "truncated",
                    PyArray1::borrow_from_array(
                        &ArrayView1::from_shape_ptr(n, base.add(l.truncated)),
                        owner,
                    )
                    .into_any(),
                ),
            ];
            for (k, a) in arrays {
                a.call_method("setflags", (), Some(&kw))?;
                d.set_item(k, a)?;
            }
        }
        Ok(d)
    }

    /// Per-env info dicts of the latest step, from this learner's view (as the in-process engine's).
    fn infos<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let n = self.n;
        let stepped = self.stepped;
        let c = self.c.as_ref().ok_or_else(closed)?;
        let m = c.meta();
        let l = *c.layout();
        let Some(bytes) = c.latest_bytes() else {
            return Ok(PyList::empty(py));
        };
        let me = match c.side().index() {
            0 => piste_rules::Agent::Left,
            _ => piste_rules::Agent::Right,
        };
        // SAFETY: an EnvInfo is plain repr(C) data; read unaligned from inside the sample.
        let info: Vec<EnvInfo> = (0..n)
            .map(|e| unsafe {
                std::ptr::read_unaligned(
                    bytes.as_ptr().add(l.info + e * size_of::<EnvInfo>()).cast(),
                )
            })
            .collect();
        let terms: Vec<f32> = bytes[l.terms..l.terms + n * l.n_terms * 4]
            .chunks_exact(4)
            .map(|b| f32::from_ne_bytes(b.try_into().expect("4 bytes")))
            .collect();
        let step = ShmStep {
            info: &info,
            terms: &terms,
            stride: l.n_terms,
            terminated: &bytes[l.terminated..l.terminated + n],
            truncated: &bytes[l.truncated..l.truncated + n],
        };
        let dicts = match &mut self.dicts {
            Some(d) => d,
            none => none.insert(ShmInfoDicts::new(py, m)?),
        };
        dicts.build(py, me, stepped, &step)
    }

    #[pyo3(signature = (timeout=None))]
    fn state_hashes(&mut self, py: Python<'_>, timeout: Option<f64>) -> PyResult<Vec<u64>> {
        let t = secs(timeout)?;
        let c = OnThisThread(self.open_mut()?);
        py.detach(move || {
            let c = c;
            c.0.state_hashes(t)
        })
        .map_err(to_py)
    }

    /// Who plays this learner's opponent from each env's (or env `env`'s) next reset on.
    #[pyo3(signature = (opponent, env=None, timeout=None))]
    fn set_opponent(
        &mut self,
        opponent: &str,
        env: Option<usize>,
        timeout: Option<f64>,
    ) -> PyResult<()> {
        let t = secs(timeout)?;
        self.open_mut()?
            .set_opponent(opponent, env, t)
            .map_err(to_py)
    }

    /// Leaves the engine (its side waits for a new learner) and releases every shared-memory
    /// resource of this learner; views still alive keep their results in private memory.
    fn close(&mut self) {
        self.c = None;
    }
}

impl ShmClient {
    fn open(&self) -> PyResult<&Client> {
        self.c.as_ref().ok_or_else(closed)
    }

    fn open_mut(&mut self) -> PyResult<&mut Client> {
        self.c.as_mut().ok_or_else(closed)
    }
}

fn closed() -> PyErr {
    raise("ConfigError", "this connection is closed".into())
}

fn fill<T: Copy + Into<f64>>(dst: &mut [f64], a: &numpy::ndarray::ArrayView2<'_, T>) {
    for (k, v) in a.iter().enumerate() {
        dst[k] = (*v).into();
    }
}

fn serde_json_string(m: &piste_ipc::Meta) -> String {
    piste_ipc::meta::to_json(m)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ShmClient>()?;
    m.add_class::<ShmPages>()?;
    Ok(())
}
