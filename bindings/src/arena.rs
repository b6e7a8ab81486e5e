//! `piste._native.Arena`: physics-only access (raw controls, joint states in the canonical order,
//! no referee), for model authors and physics checks from Python.

use std::path::PathBuf;

use numpy::{PyArray1, PyReadonlyArray1};
use piste_rules::RuleSet;
use piste_sim::SportModel;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{raise, to_py};

#[pyclass(module = "piste._native", unsendable)]
pub struct Arena {
    arena: piste_sim::Arena,
}

fn agent(name: &str) -> PyResult<usize> {
    match name {
        "left" => Ok(0),
        "right" => Ok(1),
        other => Err(raise(
            "ConfigError",
            format!("agent must be \"left\" or \"right\", not {other:?}"),
        )),
    }
}

/// `a` as `size` finite float64 values (one per joint of a player), or an ActionError naming both sizes.
fn values(name: &str, a: &Bound<'_, PyAny>, size: usize) -> PyResult<Vec<f64>> {
    let arr: PyReadonlyArray1<'_, f64> = a
        .extract()
        .or_else(|_| {
            a.call_method1("astype", ("float64",))
                .and_then(|b| b.extract())
        })
        .map_err(|_| {
            raise(
                "ActionError",
                format!("{name} must be an array of {size} numbers"),
            )
        })?;
    let v = arr
        .as_slice()
        .map_err(|_| raise("ActionError", format!("{name} must be contiguous")))?;
    if v.len() != size {
        return Err(raise(
            "ActionError",
            format!("{name} must hold {size} values, not {}", v.len()),
        ));
    }
    let out = v.to_vec();
    if let Some((i, x)) = out.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(raise(
            "ActionError",
            format!("{name}[{i}] is {x}; values must be finite"),
        ));
    }
    Ok(out)
}

#[pymethods]
impl Arena {
    /// The arena of the sport model a rule file names.
    #[new]
    fn new(rules: PathBuf) -> PyResult<Arena> {
        let set = RuleSet::from_file_in(&rules, piste_sim::vocabulary())
            .map_err(|d| raise("RulesError", d.to_string()))?;
        let model = SportModel::for_rules(&set).map_err(to_py)?;
        Ok(Arena {
            arena: piste_sim::Arena::new(model),
        })
    }

    /// Back to the initial state (every joint at 0, at rest).
    fn reset(&mut self) {
        self.arena.reset();
    }

    /// Values in one player's action: its motors (fencing: 10).
    #[getter]
    fn action_size(&self) -> usize {
        self.arena.model().action_size()
    }

    /// One player's control limits, per motor in action order: (lows, highs) (fencing: -2 and 2
    /// each); `step_controls` clamps to them.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        crate::split_bounds(self.arena.model().action_bounds())
    }

    /// The player record an actor file trained on this sport carries (docs/checkpoints.md): the
    /// model the players' bodies are, its sha256, and one player's observation and action sizes.
    #[getter]
    fn player<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = self.arena.model();
        let d = PyDict::new(py);
        d.set_item("model", &model.player.name)?;
        d.set_item("model_sha256", &model.player.sha256)?;
        d.set_item("obs_size", model.obs_size())?;
        d.set_item("action_size", model.action_size())?;
        Ok(d)
    }

    /// One env step: both players' controls (`action_size` each), clamped to the motors' range,
    /// held for 5 physics steps.
    fn step_controls(&mut self, left: &Bound<'_, PyAny>, right: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.action_size();
        let (l, r) = (values("left", left, n)?, values("right", right, n)?);
        self.arena.step_controls(&l, &r);
        Ok(())
    }

    fn joint_positions<'py>(
        &self,
        py: Python<'py>,
        agent_name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(
            py,
            &self.arena.joint_positions(agent(agent_name)?),
        ))
    }

    fn joint_velocities<'py>(
        &self,
        py: Python<'py>,
        agent_name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(
            py,
            &self.arena.joint_velocities(agent(agent_name)?),
        ))
    }

    /// Sets a player's joint positions and velocities (as many as `joint_positions` and
    /// `joint_velocities` give: a fencer's 10 and 10, an ant's 15 and 14); the solver's warm start is
    /// kept.
    fn set_joint_state(
        &mut self,
        agent_name: &str,
        positions: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let a = agent(agent_name)?;
        let (nq, nv) = self.arena.model().layout.joint_sizes();
        let (q, v) = (
            values("positions", positions, nq)?,
            values("velocities", velocities, nv)?,
        );
        self.arena.set_joint_state(a, &q, &v);
        Ok(())
    }

    /// The generated MJCF text of this arena.
    #[getter]
    fn xml(&self) -> String {
        self.arena.model().xml.clone()
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Arena>()
}
