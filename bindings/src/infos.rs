//! The info dicts a step hands to Python, one per env, from one side's view. Building them is most of
//! what Python pays per env and step, so every string is made once per engine, every dict is a copy of
//! a dict that already holds its verdict (one per env and side, rebuilt only when the verdict or the
//! opponent changed), and a step sets only the reward terms (and `episode` at an episode's end).
//! What a user reads is the same dict, key order included, as one built key by key.

use std::sync::Arc;

use piste_rules::{Agent, RuleSet};
use piste_sim::{EnvInfo, Player};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};

use crate::engine::same_player;

/// Scores below this have one cached `score` tuple each.
const SCORES: usize = 16;

/// Python strings the info dicts reuse on every step.
pub(crate) struct Strings {
    /// state, winner, cause, decided_step, end_step, score, opponent, episode, r, l.
    keys: Vec<Py<PyString>>,
    /// `reward_<term>` per reward term.
    terms: Vec<Py<PyString>>,
    agents: [Py<PyString>; 2],
    /// An info dict with every key a step sets, in order (values None): each step's dicts are copies
    /// of it (a copy takes the key table whole; setting an existing key neither grows nor rehashes).
    template: Py<PyDict>,
    /// `score` tuples by score, for scores below `SCORES` (tuples are immutable: one serves every dict).
    scores: Vec<Option<Py<PyTuple>>>,
    states: Vec<Option<Py<PyString>>>,
    causes: Vec<Option<Py<PyString>>>,
    /// Players' names by the address of their policy (0 for the learner); each entry holds its policy,
    /// so the address cannot be reused by another while cached.
    players: Vec<(usize, Player, Py<PyString>)>,
}

impl Strings {
    pub(crate) fn new(py: Python<'_>, rules: &RuleSet) -> PyResult<Strings> {
        let s = |v: &str| PyString::new(py, v).unbind();
        let keys = [
            "state",
            "winner",
            "cause",
            "decided_step",
            "end_step",
            "score",
            "opponent",
            "episode",
            "r",
            "l",
            "outcome",
        ];
        let [a, b] = rules.agent_names();
        let keys: Vec<Py<PyString>> = keys.iter().map(|k| s(k)).collect();
        let terms: Vec<Py<PyString>> = rules
            .reward_terms()
            .iter()
            .map(|t| s(&format!("reward_{}", t.name)))
            .collect();
        // The order the infos have always had: state, winner, cause, outcome, decided_step, end_step,
        // score, opponent, then the reward terms (`episode` is added at an episode's end).
        let template = PyDict::new(py);
        for i in [0, 1, 2, 10, 3, 4, 5, 6] {
            template.set_item(&keys[i], py.None())?;
        }
        for t in &terms {
            template.set_item(t, py.None())?;
        }
        Ok(Strings {
            keys,
            terms,
            agents: [s(a), s(b)],
            template: template.unbind(),
            scores: Vec::new(),
            states: Vec::new(),
            causes: Vec::new(),
            players: Vec::new(),
        })
    }

    /// A dict of every key but `episode`, holding `i`'s verdict and the opponent's name (the reward
    /// terms None, set by each step's copy).
    fn verdict_dict<'py>(
        &mut self,
        py: Python<'py>,
        rules: &RuleSet,
        me: Agent,
        i: &EnvInfo,
        opponent: &Player,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = self.template.bind(py).copy()?;
        let state = self.state(py, rules, i.state);
        let cause = self.cause(py, rules, i.cause);
        let score = self.score(py, i.score)?;
        let opponent = self.player(py, opponent);
        let k = &self.keys;
        d.set_item(&k[0], state)?;
        let winner = (i.winner >= 0).then(|| self.agents[i.winner as usize].bind(py));
        d.set_item(&k[1], winner)?;
        d.set_item(&k[2], cause)?;
        let outcome = piste_sim::Category::from_code(i.outcome)
            .map(|c| PyString::intern(py, c.side_name(me)));
        d.set_item(&k[10], outcome)?;
        d.set_item(&k[3], (i.decided_step >= 0).then_some(i.decided_step))?;
        d.set_item(&k[4], (i.end_step >= 0).then_some(i.end_step))?;
        d.set_item(&k[5], score)?;
        d.set_item(&k[6], opponent)?;
        Ok(d)
    }

    fn cached<'py>(
        py: Python<'py>,
        v: &mut Vec<Option<Py<PyString>>>,
        i: usize,
        name: impl FnOnce() -> String,
    ) -> Bound<'py, PyString> {
        if v.len() <= i {
            v.resize_with(i + 1, || None);
        }
        v[i].get_or_insert_with(|| PyString::new(py, &name()).unbind())
            .bind(py)
            .clone()
    }

    fn score<'py>(&mut self, py: Python<'py>, score: [u32; 2]) -> PyResult<Bound<'py, PyTuple>> {
        let [a, b] = score.map(|x| x as usize);
        if a >= SCORES || b >= SCORES {
            return PyTuple::new(py, score);
        }
        if self.scores.is_empty() {
            self.scores.resize_with(SCORES * SCORES, || None);
        }
        let t = &mut self.scores[a * SCORES + b];
        match t {
            Some(t) => Ok(t.bind(py).clone()),
            None => {
                let made = PyTuple::new(py, score)?;
                *t = Some(made.clone().unbind());
                Ok(made)
            }
        }
    }

    fn state<'py>(&mut self, py: Python<'py>, rules: &RuleSet, state: u32) -> Bound<'py, PyString> {
        Self::cached(py, &mut self.states, state as usize, || {
            rules
                .state_name(piste_rules::StateId(state as u16))
                .to_string()
        })
    }

    fn cause<'py>(
        &mut self,
        py: Python<'py>,
        rules: &RuleSet,
        cause: i32,
    ) -> Option<Bound<'py, PyString>> {
        match cause {
            -2 => Some(PyString::intern(py, "physics_divergence")),
            -3 => Some(PyString::intern(py, "step_cap")),
            c if c >= 0 => Some(Self::cached(py, &mut self.causes, c as usize, || {
                rules.cause_name(piste_rules::CauseId(c as u16)).to_string()
            })),
            _ => None,
        }
    }

    fn player<'py>(&mut self, py: Python<'py>, c: &Player) -> Bound<'py, PyString> {
        let at = match c {
            Player::External => 0,
            Player::Policy(p) => Arc::as_ptr(p) as *const () as usize,
        };
        if let Some((_, _, s)) = self.players.iter().find(|(a, _, _)| *a == at) {
            return s.bind(py).clone();
        }
        let s = PyString::new(py, c.name()).unbind();
        let b = s.bind(py).clone();
        // A long league run swaps opponents many times: keep the cache small.
        if self.players.len() >= 64 {
            self.players.clear();
        }
        self.players.push((at, c.clone(), s));
        b
    }
}

/// What an info dict says apart from the reward terms and `episode`: equal verdicts make equal dicts.
#[derive(Clone, Copy, PartialEq)]
struct Verdict {
    state: u32,
    winner: i32,
    cause: i32,
    outcome: i32,
    decided_step: i32,
    end_step: i32,
    score: [u32; 2],
}

impl Verdict {
    fn of(i: &EnvInfo) -> Verdict {
        Verdict {
            state: i.state,
            winner: i.winner,
            cause: i.cause,
            outcome: i.outcome,
            decided_step: i.decided_step,
            end_step: i.end_step,
            score: i.score,
        }
    }
}

/// One env's dict of its last verdict from one side (never handed out: each step gets a copy).
struct Base {
    verdict: Verdict,
    /// Held, so that the policy's address (which names it in `Strings`) is not reused meanwhile.
    opponent: Player,
    dict: Py<PyDict>,
}

/// A step's buffers, as `InfoDicts::build` reads them.
pub(crate) struct StepData<'a> {
    pub info: &'a [EnvInfo],
    /// n x 2 x n_terms
    pub terms: &'a [f32],
    pub n_terms: usize,
    pub players: &'a [[Player; 2]],
    pub terminated: &'a [u8],
    pub truncated: &'a [u8],
}

/// Builds the per-env info dicts (see the module docs).
pub(crate) struct InfoDicts {
    strings: Strings,
    /// Per side, per env.
    bases: [Vec<Option<Base>>; 2],
}

impl InfoDicts {
    pub(crate) fn new(py: Python<'_>, rules: &RuleSet) -> PyResult<InfoDicts> {
        Ok(InfoDicts {
            strings: Strings::new(py, rules)?,
            bases: [Vec::new(), Vec::new()],
        })
    }

    /// The info dicts of a step from `me`'s view: the verdict (state, winner, cause, outcome, decided
    /// and end step, score), the opponent's name, each reward term as `reward_<term>`, and at an
    /// episode's end `episode` = {"r": return, "l": length}.
    pub(crate) fn build<'py>(
        &mut self,
        py: Python<'py>,
        rules: &RuleSet,
        me: Agent,
        s: &StepData<'_>,
    ) -> PyResult<Bound<'py, PyList>> {
        let n = s.info.len();
        let strings = &mut self.strings;
        let bases = &mut self.bases[me.index()];
        bases.resize_with(n, || None);
        let k: Vec<Bound<'py, PyString>> =
            strings.keys.iter().map(|x| x.bind(py).clone()).collect();
        let terms: Vec<Bound<'py, PyString>> =
            strings.terms.iter().map(|x| x.bind(py).clone()).collect();
        let list = PyList::empty(py);
        for (e, base) in bases.iter_mut().enumerate() {
            let i = &s.info[e];
            let verdict = Verdict::of(i);
            let opponent = &s.players[e][me.opponent().index()];
            let fresh = base
                .as_ref()
                .is_some_and(|b| b.verdict == verdict && same_player(&b.opponent, opponent));
            let d = match base {
                Some(b) if fresh => b.dict.bind(py).copy()?,
                _ => {
                    let dict = strings.verdict_dict(py, rules, me, i, opponent)?;
                    let d = dict.copy()?;
                    *base = Some(Base {
                        verdict,
                        opponent: opponent.clone(),
                        dict: dict.unbind(),
                    });
                    d
                }
            };
            let row = (e * 2 + me.index()) * s.n_terms;
            for (key, v) in terms.iter().zip(&s.terms[row..row + s.n_terms]) {
                d.set_item(key, *v)?;
            }
            if s.terminated[e] != 0 || s.truncated[e] != 0 {
                let ep = PyDict::new(py);
                ep.set_item(&k[8], i.episode_return[me.index()])?;
                ep.set_item(&k[9], i.episode_length)?;
                d.set_item(&k[7], ep)?;
            }
            list.append(d)?;
        }
        Ok(list)
    }
}
