//! `piste._native.Engine`: a Rust `Batch` behind numpy arrays it owns. Each step writes into the next
//! slot of a small fixed ring of buffers, so the arrays handed out for one step stay valid (and
//! unchanged) while the following `ring - 1` steps run: SB3 reads the previous step's observations
//! after the next step returns. The GIL is released while the engine steps.
//! With `auto_reset` off (single-env Gymnasium and PettingZoo use), a finished env keeps its last
//! state until `reset`, so a render of the last step shows how the episode ended.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{ArrayView1, ArrayView2, ArrayView3};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use piste_rules::{Agent, RuleSet};
use piste_sim::{
    BUILT_IN_POLICIES, Batch, BatchSpec, EnvInfo, MatchSpec, Outputs, Player, resolve_policy,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{raise, to_py};
use crate::infos::{InfoDicts, StepData};

/// One slot of the ring.
struct Slot {
    obs: Box<[f32]>,
    final_obs: Box<[f32]>,
    rewards: Box<[f32]>,
    terminated: Box<[u8]>,
    truncated: Box<[u8]>,
    /// terminated or truncated, as SB3's `dones` (written by the step, so Python computes nothing).
    dones: Box<[bool]>,
    terms: Box<[f32]>,
    info: Box<[EnvInfo]>,
    /// Who played each side of each env in the step this slot holds: an automatic reset may already
    /// have switched the players, and the step's info must name the ones that played it.
    players: Box<[[Player; 2]]>,
}

impl Slot {
    fn new(n: usize, terms: usize, obs_size: usize, players: [Player; 2]) -> Slot {
        Slot {
            obs: vec![0.0; n * 2 * obs_size].into(),
            final_obs: vec![0.0; n * 2 * obs_size].into(),
            rewards: vec![0.0; n * 2].into(),
            terminated: vec![0; n].into(),
            truncated: vec![0; n].into(),
            dones: vec![false; n].into(),
            terms: vec![0.0; n * 2 * terms].into(),
            info: vec![EnvInfo::default(); n].into(),
            players: vec![players; n].into(),
        }
    }
}

/// A batch of matches stepped in Rust; see the module docs for the buffer ring.
#[pyclass(module = "piste._native", unsendable)]
pub struct Engine {
    batch: Batch,
    rules: Arc<RuleSet>,
    rules_path: String,
    slots: Vec<Slot>,
    next: usize,
    actions: Vec<f64>,
    n: usize,
    /// The info dicts' builder, made on first use.
    infos: Option<InfoDicts>,
    /// Envs whose episode ended in the last step.
    last_ended: usize,
}

fn player_named(name: &str) -> PyResult<Player> {
    if name == "learner" {
        return Ok(Player::External);
    }
    resolve_policy(name).map(Player::Policy).map_err(to_py)
}

fn side(name: &str) -> PyResult<Agent> {
    match name {
        "left" => Ok(Agent::Left),
        "right" => Ok(Agent::Right),
        other => Err(raise(
            "ConfigError",
            format!("side must be \"left\" or \"right\", not {other:?}"),
        )),
    }
}

#[pymethods]
impl Engine {
    #[new]
    #[pyo3(signature = (rules, n_envs, threads, params, random_init, left, right, max_episode_steps=None, ring=3, auto_reset=true, rules_seed=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rules: PathBuf,
        n_envs: usize,
        threads: usize,
        params: Vec<(String, f64)>,
        random_init: f64,
        left: &str,
        right: &str,
        max_episode_steps: Option<u32>,
        ring: usize,
        auto_reset: bool,
        rules_seed: Option<u64>,
    ) -> PyResult<Engine> {
        if ring < 2 {
            return Err(raise(
                "ConfigError",
                format!("the buffer ring needs at least 2 slots, not {ring}"),
            ));
        }
        let set = RuleSet::from_file_in(&rules, piste_sim::vocabulary())
            .map_err(|d| raise("RulesError", d.to_string()))?;
        // Every env, vector env and scenario builds its engine here: the one place that says which
        // of the file's contacts the model never reports (they would play out as timeouts).
        crate::errors::warn_rules(&set.contact_warnings())?;
        let p = set
            .resolve_params(&params)
            .map_err(|e| raise("RulesError", e.to_string()))?;
        let set = Arc::new(set);
        let spec = MatchSpec::new(set.clone(), p, random_init)
            .map_err(to_py)?
            .with_rules_seed(rules_seed);
        // Fitted here, so the slots name the policy objects the batch plays.
        let fit = |name| player_named(name)?.fitted(spec.model()).map_err(to_py);
        let players = [fit(left)?, fit(right)?];
        let batch = Batch::new(
            BatchSpec::new(spec, players.clone())
                .n_envs(n_envs)
                .threads(threads)
                .max_episode_steps(max_episode_steps)
                .auto_reset(auto_reset),
        )
        .map_err(to_py)?;
        let terms = batch.n_terms();
        let (obs_size, action_size) = (batch.obs_size(), batch.action_size());
        Ok(Engine {
            batch,
            rules: set,
            rules_path: rules.display().to_string(),
            slots: (0..ring)
                .map(|_| Slot::new(n_envs, terms, obs_size, players.clone()))
                .collect(),
            next: 0,
            actions: vec![0.0; n_envs * 2 * action_size],
            n: n_envs,
            infos: None,
            last_ended: 0,
        })
    }

    #[getter]
    fn n_envs(&self) -> usize {
        self.n
    }

    /// Values in one player's observation: the sport model's (fencing: 60).
    #[getter]
    fn obs_size(&self) -> usize {
        self.batch.obs_size()
    }

    /// Values in one player's action, one per motor: the sport model's (fencing: 10).
    #[getter]
    fn action_size(&self) -> usize {
        self.batch.action_size()
    }

    /// One player's control limits, per motor in action order: (lows, highs), the bounds of its
    /// action space (fencing: -2 and 2 each, sumo: -1 and 1); the engine clamps a control to them.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        crate::split_bounds(self.batch.action_bounds())
    }

    /// How many envs' episodes ended in the last step (0 lets a caller skip looking for them).
    #[getter]
    fn last_ended(&self) -> usize {
        self.last_ended
    }

    #[getter]
    fn ring(&self) -> usize {
        self.slots.len()
    }

    #[getter]
    fn term_names(&self) -> Vec<String> {
        self.rules
            .reward_terms()
            .iter()
            .map(|t| t.name.clone())
            .collect()
    }

    /// The outcomes this sport's terminal states can give, from either player's view, as
    /// `info["outcome"]` names them, in `SIDE_OUTCOMES`' order (foil: all seven, sumo: win, lose and
    /// draw): the columns an outcome table shows.
    #[getter]
    fn outcomes(&self) -> Vec<&'static str> {
        let possible = piste_sim::Category::of_endings(&self.rules.endings());
        piste_sim::Category::SIDE_NAMES
            .into_iter()
            .filter(|n| {
                possible
                    .iter()
                    .any(|c| c.side_name(Agent::Left) == *n || c.side_name(Agent::Right) == *n)
            })
            .collect()
    }

    #[getter]
    fn agent_names(&self) -> Vec<String> {
        self.rules
            .agent_names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[getter]
    fn rules_hash(&self) -> String {
        piste_sim::to_hex(&self.rules.source_hash())
    }

    #[getter]
    fn time_limit(&self) -> f64 {
        self.batch
            .get(0)
            .map_or(piste_sim::DEFAULT_TIME_LIMIT, |m| m.spec().time_limit())
    }

    /// Resets every env into the next slot and returns the slot. With a seed, env i starts episode 0 of
    /// (seed, i); without one, each env starts its next episode (the one an automatic reset has just
    /// begun, if it has taken no step yet, else the following one). Pending opponent changes and
    /// replay requests take effect here. The slot's rewards, flags and terms are zeroed.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, py: Python<'_>, seed: Option<u64>) -> PyResult<usize> {
        let k = self.advance();
        let slot = &mut self.slots[k];
        let batch = &mut self.batch;
        match seed {
            Some(seed) => py
                .detach(|| batch.reset(seed, &mut slot.obs))
                .map_err(to_py)?,
            None => {
                let no = batch.obs_size();
                for (e, obs) in slot.obs.chunks_mut(2 * no).enumerate() {
                    let m = batch.get(e).expect("env index below n_envs");
                    let episode = if m.step_count() == 0 {
                        m.episode()
                    } else {
                        m.episode() + 1
                    };
                    let (seed, index) = (m.seed(), m.env_index());
                    batch
                        .reset_env(e, seed, index, episode, obs)
                        .map_err(to_py)?;
                }
            }
        }
        slot.rewards.fill(0.0);
        slot.terminated.fill(0);
        slot.truncated.fill(0);
        slot.dones.fill(false);
        slot.terms.fill(0.0);
        slot.info.fill(EnvInfo::default());
        for (e, p) in slot.players.iter_mut().enumerate() {
            *p = [
                batch.player(e, Agent::Left).clone(),
                batch.player(e, Agent::Right).clone(),
            ];
        }
        Ok(k)
    }

    /// One step of every env into the next slot; returns the slot. `left` / `right` are (n_envs, 10)
    /// float32 or float64 arrays for the sides played by learners (None for in-engine opponents).
    #[pyo3(signature = (left=None, right=None))]
    fn step(
        &mut self,
        py: Python<'_>,
        left: Option<&Bound<'_, PyAny>>,
        right: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        for (s, given) in [(Agent::Left, left), (Agent::Right, right)] {
            let external = (0..self.n).all(|e| matches!(self.batch.player(e, s), Player::External));
            match given {
                Some(a) => self.copy_actions(s, a)?,
                None if external => {
                    return Err(raise(
                        "ActionError",
                        format!(
                            "the {} side is played by a learner: pass its actions",
                            side_name(s)
                        ),
                    ));
                }
                None => {}
            }
        }
        let k = self.advance();
        let slot = &mut self.slots[k];
        for (e, p) in slot.players.iter_mut().enumerate() {
            // Arc clones (no allocation), and only where the player changed since this slot's last use.
            for (q, s) in p.iter_mut().zip([Agent::Left, Agent::Right]) {
                let now = self.batch.player(e, s);
                if !same_player(q, now) {
                    q.clone_from(now);
                }
            }
        }
        let mut out = Outputs {
            obs: &mut slot.obs,
            rewards: &mut slot.rewards,
            terminated: &mut slot.terminated,
            truncated: &mut slot.truncated,
            final_obs: &mut slot.final_obs,
            terms: &mut slot.terms,
            info: &mut slot.info,
        };
        let (batch, actions) = (&mut self.batch, &mut self.actions);
        let result = py.detach(|| batch.step(actions, &mut out));
        if result.is_err() {
            // Nothing was stepped: the slot is not handed out.
            self.next = (self.next + self.slots.len() - 1) % self.slots.len();
        }
        result.map_err(to_py)?;
        let slot = &mut self.slots[k];
        let mut ended = 0;
        for ((d, a), b) in slot
            .dones
            .iter_mut()
            .zip(&slot.terminated)
            .zip(&slot.truncated)
        {
            *d = *a | *b != 0;
            ended += *d as usize;
        }
        self.last_ended = ended;
        if let Some(e) = self.batch.take_record_errors().into_iter().next() {
            return Err(to_py(e));
        }
        Ok(k)
    }

    /// Views (no copies) of a slot's buffers: obs (n, 2, 60), rewards (n, 2), terminated (n,) and
    /// truncated (n,) as uint8, dones (n,) bool (terminated or truncated), final_obs (n, 2, 60), terms
    /// (n, 2, n_terms).
    fn views<'py>(slf: &Bound<'py, Self>, slot: usize) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = slf.borrow();
        let s = this
            .slots
            .get(slot)
            .ok_or_else(|| raise("ConfigError", format!("slot {slot} out of range")))?;
        let n = this.n;
        let t = this.batch.n_terms();
        let no = this.batch.obs_size();
        let owner = slf.clone().into_any();
        let d = PyDict::new(py);
        // SAFETY: every buffer is a boxed slice the Engine owns and never reallocates; each view keeps
        // the Engine alive through its base object, so the memory outlives the arrays.
        unsafe {
            fn v3(b: &[f32], n: usize, m: usize) -> ArrayView3<'_, f32> {
                ArrayView3::from_shape((n, 2, m), b).expect("buffer sized at construction")
            }
            d.set_item(
                "obs",
                PyArray3::borrow_from_array(&v3(&s.obs, n, no), owner.clone()),
            )?;
            d.set_item(
                "final_obs",
                PyArray3::borrow_from_array(&v3(&s.final_obs, n, no), owner.clone()),
            )?;
            d.set_item(
                "terms",
                PyArray3::borrow_from_array(&v3(&s.terms, n, t), owner.clone()),
            )?;
            d.set_item(
                "rewards",
                PyArray2::borrow_from_array(
                    &ArrayView2::from_shape((n, 2), &s.rewards).expect("sized"),
                    owner.clone(),
                ),
            )?;
            d.set_item(
                "terminated",
                PyArray1::borrow_from_array(&ArrayView1::from(&*s.terminated), owner.clone()),
            )?;
            d.set_item(
                "truncated",
                PyArray1::borrow_from_array(&ArrayView1::from(&*s.truncated), owner.clone()),
            )?;
            d.set_item(
                "dones",
                PyArray1::borrow_from_array(&ArrayView1::from(&*s.dones), owner),
            )?;
        }
        Ok(d)
    }

    /// Per-env info dicts of a slot, from `side`'s view: the verdict (state, winner, cause, decided
    /// and end step, score), the opponent's name, each reward term as `reward_<term>`, and at an
    /// episode's end `episode` = {"r": return, "l": length}. Every key and name is a string made once
    /// per engine, so a step builds only the dicts and their numbers.
    fn infos<'py>(
        &mut self,
        py: Python<'py>,
        slot: usize,
        side_name: &str,
    ) -> PyResult<Bound<'py, PyList>> {
        let me = side(side_name)?;
        if slot >= self.slots.len() {
            return Err(raise("ConfigError", format!("slot {slot} out of range")));
        }
        let dicts = match &mut self.infos {
            Some(d) => d,
            none => none.insert(InfoDicts::new(py, &self.rules)?),
        };
        let s = &self.slots[slot];
        let data = StepData {
            info: &s.info,
            terms: &s.terms,
            n_terms: self.batch.n_terms(),
            players: &s.players,
            terminated: &s.terminated,
            truncated: &s.truncated,
        };
        dicts.build(py, &self.rules, me, &data)
    }

    /// Who plays `side` from each env's next reset on: "learner" or a built-in opponent's name.
    #[pyo3(signature = (side_name, opponent, env=None))]
    fn set_opponent(
        &mut self,
        side_name: &str,
        opponent: &str,
        env: Option<usize>,
    ) -> PyResult<()> {
        let s = side(side_name)?;
        // Fitted once, so every env it is given to shares the one policy object.
        let c = player_named(opponent)?
            .fitted(self.batch.model())
            .map_err(to_py)?;
        let envs: Vec<usize> = match env {
            Some(e) => vec![e],
            None => (0..self.n).collect(),
        };
        for e in envs {
            self.batch.set_player(e, s, c.clone()).map_err(to_py)?;
        }
        Ok(())
    }

    /// The name of who plays `side` in `env` now.
    fn opponent_name(&self, side_name: &str, env: usize) -> PyResult<String> {
        let s = side(side_name)?;
        if env >= self.n {
            return Err(raise(
                "ConfigError",
                format!("env {env} out of range (n_envs = {})", self.n),
            ));
        }
        Ok(self.batch.player(env, s).name().to_string())
    }

    /// Records env `env`'s next episode into a replay file (written when the episode ends).
    fn record_next_episode(&mut self, env: usize, path: PathBuf) -> PyResult<()> {
        let rules = self.rules_path.clone();
        self.batch
            .record_next_episode(env, &rules, path)
            .map_err(to_py)
    }

    /// Env `env`'s joint positions of the whole model (qpos), for rendering.
    fn qpos<'py>(&self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let m = self.batch.get(env).ok_or_else(|| {
            raise(
                "ConfigError",
                format!("env {env} out of range (n_envs = {})", self.n),
            )
        })?;
        Ok(PyArray1::from_slice(py, m.arena().data().qpos()))
    }

    /// The generated MJCF text of the sport's model (for rendering with MuJoCo's own Python package).
    #[getter]
    fn model_xml(&self) -> String {
        self.batch
            .get(0)
            .map(|m| m.spec().model().xml.clone())
            .unwrap_or_default()
    }

    /// Each env's state hash.
    fn state_hashes(&self) -> Vec<u64> {
        self.batch.state_hashes()
    }
}

impl Engine {
    fn advance(&mut self) -> usize {
        let k = self.next;
        self.next = (self.next + 1) % self.slots.len();
        k
    }

    fn copy_actions(&mut self, s: Agent, given: &Bound<'_, PyAny>) -> PyResult<()> {
        // A downcast that fails builds no Python exception (an extract would, for every float32 step).
        if let Ok(a) = given.cast::<PyArray2<f32>>() {
            // float32 actions widen exactly to float64, element by element (no temporary array).
            self.write_actions(s, a.try_readonly()?.as_array())
        } else if let Ok(a) = given.cast::<PyArray2<f64>>() {
            self.write_actions(s, a.try_readonly()?.as_array())
        } else {
            let dtype = given
                .getattr("dtype")
                .map(|d| d.to_string())
                .unwrap_or_else(|_| given.get_type().to_string());
            let shape = given
                .getattr("shape")
                .map(|d| d.to_string())
                .unwrap_or_default();
            Err(raise(
                "ActionError",
                format!(
                    "{} actions must be a float32 or float64 array of shape ({}, {}); got {dtype} {shape}",
                    side_name(s),
                    self.n,
                    self.batch.action_size()
                ),
            ))
        }
    }

    fn write_actions<T: Copy + Into<f64>>(
        &mut self,
        s: Agent,
        a: numpy::ndarray::ArrayView2<'_, T>,
    ) -> PyResult<()> {
        let na = self.batch.action_size();
        if a.shape() != [self.n, na] {
            return Err(raise(
                "ActionError",
                format!(
                    "{} actions must have shape ({}, {na}); got {:?}",
                    side_name(s),
                    self.n,
                    a.shape()
                ),
            ));
        }
        for e in 0..self.n {
            for j in 0..na {
                self.actions[e * 2 * na + s.index() * na + j] = a[[e, j]].into();
            }
        }
        Ok(())
    }
}

/// Whether two players are the same one (the same policy object, or both the learner).
pub(crate) fn same_player(a: &Player, b: &Player) -> bool {
    match (a, b) {
        (Player::External, Player::External) => true,
        (Player::Policy(x), Player::Policy(y)) => Arc::ptr_eq(x, y),
        _ => false,
    }
}

fn side_name(s: Agent) -> &'static str {
    match s {
        Agent::Left => "left",
        Agent::Right => "right",
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Engine>()?;
    m.add("BUILT_IN_OPPONENTS", BUILT_IN_POLICIES.to_vec())?;
    Ok(())
}
