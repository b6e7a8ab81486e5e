//! The info dicts a connected learner's step returns (`piste._native.ShmClient.infos`), as the
//! in-process engine's say them: every key and name is a Python string made once per client from the
//! engine's metadata, and every dict is a copy of one that already holds every key in order, so a
//! step builds only the dicts and their values.

use piste_ipc::Meta;
use piste_rules::Agent;
use piste_sim::EnvInfo;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

/// Python strings and the template dict, made from the engine's metadata on first use.
pub(crate) struct ShmInfoDicts {
    /// state, winner, cause, outcome, decided_step, end_step, score, opponent, episode, r, l.
    keys: Vec<Py<PyString>>,
    /// `reward_<term>` per reward term.
    terms: Vec<Py<PyString>>,
    states: Vec<Py<PyString>>,
    causes: Vec<Py<PyString>>,
    agents: Vec<Py<PyString>>,
    /// The opponent's name as the engine was started, per side.
    players: [Py<PyString>; 2],
    /// A stepped info's keys in order (values None): state ... score, the reward terms, opponent (at an
    /// episode's end `episode` comes before `opponent`).
    template: Py<PyDict>,
}

/// A step's bytes, as `ShmInfoDicts::build` reads them.
pub(crate) struct ShmStep<'a> {
    pub info: &'a [EnvInfo],
    /// n x `stride`, this learner's side (the first of each row's values are the named terms').
    pub terms: &'a [f32],
    pub stride: usize,
    pub terminated: &'a [u8],
    pub truncated: &'a [u8],
}

impl ShmInfoDicts {
    pub(crate) fn new(py: Python<'_>, m: &Meta) -> PyResult<ShmInfoDicts> {
        let s = |v: &str| PyString::new(py, v).unbind();
        let names = |v: &[String]| v.iter().map(|x| s(x)).collect::<Vec<_>>();
        let keys = [
            "state",
            "winner",
            "cause",
            "outcome",
            "decided_step",
            "end_step",
            "score",
            "opponent",
            "episode",
            "r",
            "l",
        ]
        .into_iter()
        .map(s)
        .collect::<Vec<_>>();
        let terms: Vec<Py<PyString>> = m
            .term_names
            .iter()
            .map(|t| s(&format!("reward_{t}")))
            .collect();
        let template = PyDict::new(py);
        for k in &keys[..7] {
            template.set_item(k, py.None())?;
        }
        for t in &terms {
            template.set_item(t, py.None())?;
        }
        template.set_item(&keys[7], py.None())?;
        Ok(ShmInfoDicts {
            keys,
            terms,
            states: names(&m.state_names),
            causes: names(&m.cause_names),
            agents: names(&m.agent_names),
            players: [s(&m.players[0]), s(&m.players[1])],
            template: template.unbind(),
        })
    }

    /// The infos of the latest results from `me`'s view; before any step, only the opponent's name.
    pub(crate) fn build<'py>(
        &self,
        py: Python<'py>,
        me: Agent,
        stepped: bool,
        s: &ShmStep<'_>,
    ) -> PyResult<Bound<'py, PyList>> {
        let k: Vec<Bound<'py, PyString>> = self.keys.iter().map(|x| x.bind(py).clone()).collect();
        let opponent = self.players[me.opponent().index()].bind(py);
        let list = PyList::empty(py);
        for (e, i) in s.info.iter().enumerate() {
            if !stepped {
                let d = PyDict::new(py);
                d.set_item(&k[7], opponent)?;
                list.append(d)?;
                continue;
            }
            let d = self.template.bind(py).copy()?;
            d.set_item(&k[0], name(py, &self.states, i.state as i64))?;
            d.set_item(&k[1], name(py, &self.agents, i.winner as i64))?;
            let cause = match i.cause {
                -2 => Some(PyString::intern(py, "physics_divergence")),
                -3 => Some(PyString::intern(py, "step_cap")),
                c => name(py, &self.causes, c as i64),
            };
            d.set_item(&k[2], cause)?;
            let outcome = piste_sim::Category::from_code(i.outcome)
                .map(|c| PyString::intern(py, c.side_name(me)));
            d.set_item(&k[3], outcome)?;
            d.set_item(&k[4], (i.decided_step >= 0).then_some(i.decided_step))?;
            d.set_item(&k[5], (i.end_step >= 0).then_some(i.end_step))?;
            d.set_item(&k[6], PyTuple::new(py, i.score)?)?;
            for (key, v) in self
                .terms
                .iter()
                .zip(&s.terms[e * s.stride..(e + 1) * s.stride])
            {
                d.set_item(key, *v)?;
            }
            d.set_item(&k[7], opponent)?;
            if s.terminated[e] != 0 || s.truncated[e] != 0 {
                // `episode` comes before `opponent` in these infos: move the latter behind it.
                let ep = PyDict::new(py);
                ep.set_item(&k[9], i.episode_return[me.index()])?;
                ep.set_item(&k[10], i.episode_length)?;
                d.del_item(&k[7])?;
                d.set_item(&k[8], ep)?;
                d.set_item(&k[7], opponent)?;
            }
            list.append(d)?;
        }
        Ok(list)
    }
}

/// `v[at]`, or None where `at` is negative or past the end (as the engine's own names are looked up).
fn name<'py>(py: Python<'py>, v: &[Py<PyString>], at: i64) -> Option<Bound<'py, PyString>> {
    usize::try_from(at)
        .ok()
        .and_then(|at| v.get(at))
        .map(|x| x.bind(py).clone())
}
