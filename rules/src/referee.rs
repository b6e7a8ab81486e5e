//! The referee: runs a compiled rule set one step at a time.
//!
//! One step, in this order:
//! 1. the step's events: those handed in (engine contacts or scripted events of any kind) and the
//!    `when` events the referee evaluates for both fencers;
//! 2. in the order of the file's `priority`: for each event, the left fencer's then the right's
//!    (where both had it, first once to the state's `by both` rules; if one is taken, neither
//!    fencer's is offered alone); for each timer, its expiry if due. Each is offered to the current
//!    state, whose first matching rule (file order, `by` filter, guard) is taken;
//! 3. the current state's `when` rules (at most one is taken per step);
//! 4. the shaped reward terms of both fencers (when the bodies are measured), then `prev` memory;
//! 5. if this is the episode's last step (the first decisive step plus `end after`), the match
//!    rewards of the terminal state reached.
//!
//! `step` allocates nothing: all buffers are sized in `new`.

use std::hash::Hasher;
use std::sync::Arc;

use crate::agent::Agent;
use crate::ast::VarOp;
use crate::expr::{EvalContext, FencerRef};
use crate::measure::Measure;
use crate::outcome::Ending;
use crate::params::{Params, steps_of};
use crate::ruleset::{
    CauseId, Compiled, Effect, EventId, EventKind, RuleSet, Source, StateId, StepLength,
    Transition, Whom,
};
use crate::timer::TimerState;

/// The match as the referee sees it after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// The step just processed (0 after a reset).
    pub step: u32,
    /// The current state.
    pub state: StateId,
    /// A decisive event has happened (a terminal state was entered).
    pub decided: bool,
    /// This step is the episode's last step (the engine sets `terminated`).
    pub done: bool,
    /// The winner of the current terminal state (`None` for a draw, a foul, a timeout, or undecided).
    pub winner: Option<Agent>,
    /// Why the current terminal state was reached.
    pub cause: Option<CauseId>,
    /// How the match ended, as the current terminal state declares it (`None` while undecided).
    pub ending: Option<Ending>,
    /// The step of the first decisive event.
    pub decided_step: Option<u32>,
    /// The episode's last step, once decided.
    pub end_step: Option<u32>,
    /// Match rewards, paid once, on the last step; 0 otherwise.
    pub match_reward: [f64; 2],
    /// Touches scored.
    pub score: [u32; 2],
    /// The rules put both fencers back on guard this step: the engine resets their poses before the
    /// next step.
    pub on_guard: bool,
}

/// An event of one step: which event, for which fencer, and when within the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Event {
    /// The event.
    pub event: EventId,
    /// The fencer it fired for.
    pub agent: Agent,
    /// The physics substep of the step (from 0) in which it first happened, which orders a step's
    /// events of both fencers for `first(...)`; `END_OF_STEP` for an event of the whole step.
    pub substep: u8,
}

impl Event {
    /// The time of an event of the whole step (a condition, a scripted event given no substep):
    /// after every substep, and level with any other such event.
    pub const END_OF_STEP: u8 = 254;
    /// No such event this step.
    const NONE: u8 = u8::MAX;

    /// An event of the whole step.
    pub fn new(event: EventId, agent: Agent) -> Event {
        Event {
            event,
            agent,
            substep: Event::END_OF_STEP,
        }
    }
}

/// What a step offers to the current state's `on` rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Offer {
    /// One fencer's event.
    One(Agent),
    /// An event both fencers had on this step, to the `by both` rules only.
    Both,
    /// A timer's expiry.
    Timer,
}

/// Runs one match of a rule set.
#[derive(Clone)]
pub struct Referee {
    c: Arc<Compiled>,
    params: Vec<f64>,
    step: u32,
    state: StateId,
    entered: u32,
    timers: Vec<TimerState>,
    scores: [u32; 2],
    recorded: Option<Agent>,
    decided_step: Option<u32>,
    end_step: Option<u32>,
    done: bool,
    on_guard: bool,
    match_reward: [f64; 2],
    prev_mem: [Vec<f64>; 2],
    prev_step: Option<u32>,
    prev_scratch: Vec<f64>,
    fired: Vec<[bool; 2]>,
    /// When in this step each event first happened, per fencer (`Event::substep`; `Event::NONE`).
    arrival: Vec<[u8; 2]>,
    /// The arrivals of the event being offered to the state, which `first(...)` compares.
    offered: [u8; 2],
    terms: [Vec<f64>; 2],
    reward: [f64; 2],
    verdict: Verdict,
    non_finite: Option<NonFinite>,
    /// The per-fencer variables, by agent index then variable index.
    vars: [Vec<f64>; 2],
    /// The key of this episode's draw stream (`seed_draws`) and the draws made in it.
    draw_key: u64,
    draws: u64,
}

/// A value of the rule file that came out NaN or infinite on a step (a shaped term or a `let` it
/// uses, an event condition, a guard, a `when` condition, a match reward, a variable), or a timer's
/// duration out of range. It is an error of the rule file; the engine stops with it rather than
/// paying an infinite reward, reading a condition as false or running a timer for no steps.
#[derive(Debug, Clone, PartialEq)]
pub struct NonFinite {
    /// What: "reward term `NAME`", "the condition of event `NAME`", "the duration of timer `NAME`", ...
    pub what: String,
    /// Which kind of value it is, which decides the message.
    pub kind: NonFiniteKind,
    /// The fencer it was evaluated for, and that fencer's name in the rules (`None` for a value of
    /// no fencer: a timer's rule in a plain state, `at start`).
    pub agent: Option<Agent>,
    pub fencer: Option<String>,
    /// The step (from 1; 0 for `at start`).
    pub step: u32,
    /// The value (for a condition, 0: the operand of a comparison was NaN or infinite).
    pub value: f64,
}

/// The kinds of value a `NonFinite` reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NonFiniteKind {
    /// A comparison of an event condition, a guard or a `when` condition met NaN or infinity.
    Condition,
    /// A shaped reward term.
    Term,
    /// A terminal state's match reward.
    MatchReward,
    /// A per-fencer variable.
    Variable,
    /// The duration a `start` action computed: NaN, infinite, negative or above `MAX_STEPS`.
    Duration,
}

impl std::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let side = self
            .fencer
            .as_ref()
            .map_or(String::new(), |n| format!(" for {n}"));
        let (what, v, step) = (&self.what, self.value, self.step);
        match self.kind {
            NonFiniteKind::Variable => write!(
                f,
                "{what} became {v}{side} at step {step}; a variable must stay finite"
            ),
            NonFiniteKind::Term => write!(
                f,
                "{what} is {v}{side} at step {step}; a reward must be finite (a division by zero, or the log or square root of a value out of range?)"
            ),
            NonFiniteKind::MatchReward => write!(
                f,
                "{what} is {v}{side} at step {step}; a match reward must be finite"
            ),
            NonFiniteKind::Duration => write!(
                f,
                "{what} is {v} steps{side} at step {step}; a timer's duration must be a finite number of steps from 0 to {}",
                crate::limits::MAX_STEPS
            ),
            NonFiniteKind::Condition => write!(
                f,
                "{what} compares a NaN or infinite value{side} at step {step}; a condition must compare finite values (a division by zero?)"
            ),
        }
    }
}

impl std::fmt::Debug for Referee {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Referee")
            .field("rules", &self.c.root_name)
            .field("step", &self.step)
            .field("state", &self.c.instances[usize::from(self.state.0)].name)
            .field("scores", &self.scores)
            .field("decided_step", &self.decided_step)
            .field("end_step", &self.end_step)
            .finish()
    }
}

impl Referee {
    /// A referee at step 0 in the initial state. `params` should come from this rule set
    /// (`default_params`, `resolve_params`); values of another rule set are matched by name, and a
    /// parameter they lack keeps its default.
    pub fn new(rules: &RuleSet, params: &Params) -> Referee {
        let c = rules.c.clone();
        let values: Vec<f64> = if params.names() == &c.param_names[..] {
            params.values().to_vec()
        } else {
            c.params
                .iter()
                .map(|p| params.get(&p.name).unwrap_or(p.default))
                .collect()
        };
        let slots = c.prev_len;
        let n_vars = c.vars.len();
        let n_terms = c.terms.len();
        let mut r = Referee {
            params: values,
            step: 0,
            state: c.initial,
            entered: 0,
            timers: vec![TimerState::default(); c.timers.len()],
            scores: [0; 2],
            recorded: None,
            decided_step: None,
            end_step: None,
            done: false,
            on_guard: false,
            match_reward: [0.0; 2],
            prev_mem: [vec![0.0; slots], vec![0.0; slots]],
            prev_step: None,
            prev_scratch: vec![0.0; slots],
            fired: vec![[false; 2]; c.events.len()],
            arrival: vec![[Event::NONE; 2]; c.events.len()],
            offered: [Event::NONE; 2],
            terms: [vec![0.0; n_terms], vec![0.0; n_terms]],
            reward: [0.0; 2],
            verdict: Verdict {
                step: 0,
                state: c.initial,
                decided: false,
                done: false,
                winner: None,
                cause: None,
                ending: None,
                decided_step: None,
                end_step: None,
                match_reward: [0.0; 2],
                score: [0; 2],
                on_guard: false,
            },
            non_finite: None,
            vars: [vec![0.0; n_vars], vec![0.0; n_vars]],
            draw_key: 0,
            draws: 0,
            c,
        };
        r.reset();
        r
    }

    /// Back to the initial state at step 0, and the `at start` actions run.
    pub fn reset(&mut self) {
        self.non_finite = None;
        self.step = 0;
        self.state = self.c.initial;
        self.entered = 0;
        self.timers
            .iter_mut()
            .for_each(|t| *t = TimerState::default());
        self.scores = [0; 2];
        self.recorded = None;
        for vars in &mut self.vars {
            for (v, d) in vars.iter_mut().zip(&self.c.vars) {
                *v = d.init;
            }
        }
        self.draws = 0;
        self.decided_step = None;
        self.end_step = None;
        self.done = false;
        self.on_guard = false;
        self.match_reward = [0.0; 2];
        for m in &mut self.prev_mem {
            m.iter_mut().for_each(|v| *v = 0.0);
        }
        self.prev_step = None;
        for t in &mut self.terms {
            t.iter_mut().for_each(|v| *v = 0.0);
        }
        self.reward = [0.0; 2];
        let c = self.c.clone();
        for a in &c.start_actions {
            self.act(a, None);
        }
        self.on_guard = false;
        self.verdict = self.make_verdict();
    }

    /// Advances one step (the first call after a reset is step 1). `events` are this step's events;
    /// duplicates count once, their order does not matter (the file's `priority` decides). With
    /// `measure`, the `when` events over the bodies and the shaped terms are evaluated too; without
    /// it shaped terms are 0. After the episode's last step, returns the final verdict and changes
    /// nothing.
    pub fn step(&mut self, events: &[Event], measure: Option<&dyn Measure>) -> Verdict {
        if self.done {
            return self.verdict;
        }
        let c = self.c.clone();
        self.step = self.step.saturating_add(1);
        let now = self.step;
        self.on_guard = false;
        self.match_reward = [0.0; 2];
        for f in &mut self.fired {
            *f = [false; 2];
        }
        for a in &mut self.arrival {
            *a = [Event::NONE; 2];
        }

        // 1. The step's events; an event's time is its earliest (an alternative's for its parent).
        for e in events {
            let i = usize::from(e.event.0);
            if let Some(decl) = c.events.get(i) {
                let target = decl.parent.map_or(i, |p| usize::from(p.0));
                let k = e.agent.index();
                self.fired[target][k] = true;
                let at = &mut self.arrival[target][k];
                *at = (*at).min(e.substep.min(Event::END_OF_STEP));
            }
        }
        for (i, decl) in c.events.iter().enumerate() {
            if let EventKind::Condition(cond) = &decl.kind {
                if measure.is_none() && cond.uses_measure {
                    continue;
                }
                for a in Agent::BOTH {
                    let cx = self.cx(Some(a), measure);
                    let fired = cond.node.truth(&cx);
                    if cx.non_finite.get() {
                        self.fault(
                            || format!("the condition of event `{}`", decl.name),
                            NonFiniteKind::Condition,
                            Some(a),
                            0.0,
                        );
                    }
                    if fired {
                        self.fired[i][a.index()] = true;
                        let at = &mut self.arrival[i][a.index()];
                        *at = (*at).min(Event::END_OF_STEP);
                    }
                }
            }
        }

        // 2. In priority order.
        for src in &c.priority {
            match *src {
                Source::Event(e) => {
                    let fired = self.fired[usize::from(e.0)];
                    // Both fencers' events first as one, to the state's `by both` rules; one taken
                    // is the event's whole effect this step.
                    if fired == [true; 2] && self.offer(&c, *src, Offer::Both, measure) {
                        continue;
                    }
                    for a in Agent::BOTH {
                        if fired[a.index()] {
                            self.offer(&c, *src, Offer::One(a), measure);
                        }
                    }
                }
                Source::Timer(t) => {
                    if self.timers[t].take_expiry(now) {
                        self.offer(&c, *src, Offer::Timer, measure);
                    }
                }
            }
        }

        // 3. `when` rules.
        self.whens(&c, measure);

        // 4. Shaped terms and `prev` memory.
        for a in Agent::BOTH {
            for (k, term) in c.terms.iter().enumerate() {
                let v = match measure {
                    Some(_) => {
                        let cx = self.cx(Some(a), measure);
                        let w = self.params.get(term.weight_index).copied().unwrap_or(0.0);
                        let sign = if term.penalty { -1.0 } else { 1.0 };
                        let x = term.expr.num(&cx);
                        if !(x.is_finite() && (sign * w * x).is_finite()) {
                            self.fault(
                                || format!("reward term `{}`", term.name),
                                NonFiniteKind::Term,
                                Some(a),
                                x,
                            );
                        }
                        sign * w * x
                    }
                    None => 0.0,
                };
                self.terms[a.index()][k] = v;
            }
        }
        if measure.is_some() && !c.prev_exprs.is_empty() {
            // Moved out while the expressions read `self` (no allocation: an empty Vec takes its place).
            let mut scratch = std::mem::take(&mut self.prev_scratch);
            for a in Agent::BOTH {
                for (e, &off) in c.prev_exprs.iter().zip(&c.prev_offsets) {
                    let cx = self.cx(Some(a), measure);
                    if matches!(e.ty, crate::expr::Ty::Nums(_)) {
                        let n = e.len(&cx).min(crate::expr::prev_width(e.ty));
                        for (i, v) in scratch[off..off + n].iter_mut().enumerate() {
                            *v = e.elem(i, &cx);
                        }
                    } else {
                        scratch[off] = e.num(&cx);
                    }
                }
                self.prev_mem[a.index()].copy_from_slice(&scratch);
            }
            self.prev_scratch = scratch;
            self.prev_step = Some(now);
        }

        // After a pose reset the bodies jump: `prev` starts afresh, as after a reset, so that a
        // difference such as `prev(d) - d` is 0 on the next step rather than the jump.
        if self.on_guard {
            self.prev_step = None;
        }

        // 5. The end.
        if self.end_step.is_some_and(|end| now >= end) {
            self.done = true;
            self.match_reward = self.match_rewards(&c);
        }
        for a in Agent::BOTH {
            let mut r = self.match_reward[a.index()];
            for v in &self.terms[a.index()] {
                r += v;
            }
            self.reward[a.index()] = r;
        }
        self.verdict = self.make_verdict();
        self.verdict
    }

    /// The first value of the rule file that came out NaN or infinite in this episode, if any: the
    /// engine turns it into an error (see `NonFinite`).
    pub fn non_finite(&self) -> Option<&NonFinite> {
        self.non_finite.as_ref()
    }

    /// Keeps the episode's first fault of the rule file (`what` is built only then).
    fn fault(
        &mut self,
        what: impl FnOnce() -> String,
        kind: NonFiniteKind,
        agent: Option<Agent>,
        value: f64,
    ) {
        if self.non_finite.is_none() {
            self.non_finite = Some(NonFinite {
                what: what(),
                kind,
                agent,
                fencer: agent.map(|a| self.c.agents[a.index()].clone()),
                step: self.step,
                value,
            });
        }
    }

    /// Keys the stream `random()` and `coin()` draw from, and starts it afresh. The engine calls it
    /// before each episode's reset with a key derived from the match's seed, env and episode, so
    /// that a replay draws the same; `reset` keeps the key and restarts its stream. A rule set that
    /// never draws is unaffected.
    pub fn seed_draws(&mut self, key: u64) {
        self.draw_key = key;
        self.draws = 0;
    }

    /// How many draws this episode has made.
    pub fn draw_count(&self) -> u64 {
        self.draws
    }

    /// A per-fencer variable's value by its index in `RuleSet::vars` (a flag: 1 or 0).
    pub fn var(&self, agent: Agent, index: usize) -> f64 {
        self.vars[agent.index()].get(index).copied().unwrap_or(0.0)
    }

    /// The fencer last recorded by a `record` action, if any.
    pub fn recorded(&self) -> Option<Agent> {
        self.recorded
    }

    /// The verdict of the last step (or of the reset).
    pub fn verdict(&self) -> Verdict {
        self.verdict
    }

    /// This step's weighted shaped terms of that fencer, in `reward_terms()` order (penalties are
    /// negative).
    pub fn term_values(&self, agent: Agent) -> &[f64] {
        &self.terms[agent.index()]
    }

    /// This step's reward of that fencer: the match reward plus the term values, added in that order.
    pub fn reward(&self, agent: Agent) -> f64 {
        self.reward[agent.index()]
    }

    /// The parameter values this referee runs with, in `RuleSet::params` order.
    pub fn param_values(&self) -> &[f64] {
        &self.params
    }

    /// Feeds every dynamic bit to `h`: step, state, entry step, timers, scores, the recorded fencer,
    /// decision and end steps, the last verdict's rewards and flags, the shaped terms and the `prev`
    /// memory (floats by their bits); the variables, the draw stream and the step's event times only
    /// where the rule file has variables, draws or reads the times (`first(...)`).
    pub fn hash_state<H: Hasher>(&self, h: &mut H) {
        h.write_u32(self.step);
        h.write_u16(self.state.0);
        h.write_u32(self.entered);
        for t in &self.timers {
            h.write_u32(t.expires_at.map_or(u32::MAX, |x| x));
            h.write_u8(u8::from(t.running()));
            h.write_u8(u8::from(t.expired));
        }
        h.write_u32(self.scores[0]);
        h.write_u32(self.scores[1]);
        h.write_u8(self.recorded.map_or(2, |a| a as u8));
        h.write_u32(self.decided_step.map_or(u32::MAX, |x| x));
        h.write_u32(self.end_step.map_or(u32::MAX, |x| x));
        h.write_u8(u8::from(self.done));
        h.write_u8(u8::from(self.on_guard));
        for v in self.match_reward.iter().chain(&self.reward) {
            h.write_u64(v.to_bits());
        }
        for t in &self.terms {
            for v in t {
                h.write_u64(v.to_bits());
            }
        }
        h.write_u32(self.prev_step.map_or(u32::MAX, |x| x));
        for m in &self.prev_mem {
            for v in m {
                h.write_u64(v.to_bits());
            }
        }
        // Only what the rule file uses, so that a file without variables or draws hashes as before.
        for vars in &self.vars {
            for v in vars {
                h.write_u64(v.to_bits());
            }
        }
        if self.c.draws {
            h.write_u64(self.draw_key);
            h.write_u64(self.draws);
        }
        if self.c.reads_order {
            for a in &self.arrival {
                h.write_u8(a[0]);
                h.write_u8(a[1]);
            }
        }
    }

    /// Whether any timer runs.
    pub(crate) fn timers_running(&self) -> bool {
        self.timers.iter().any(TimerState::running)
    }

    fn cx<'a>(&'a self, me: Option<Agent>, measure: Option<&'a dyn Measure>) -> EvalContext<'a> {
        let who = me.unwrap_or(Agent::Left).index();
        EvalContext {
            params: &self.params,
            step: self.step,
            since_entry: self.step.saturating_sub(self.entered),
            me,
            scores: self.scores,
            timers: &self.timers,
            recorded: self.recorded,
            measure,
            prev: &self.prev_mem[who],
            prev_valid: self.prev_step.is_some() && self.prev_step == self.step.checked_sub(1),
            prev_exprs: &self.c.prev_exprs,
            prev_offsets: &self.c.prev_offsets,
            vars: [&self.vars[0], &self.vars[1]],
            draw_key: self.draw_key,
            draws: std::cell::Cell::new(self.draws),
            offered: self.offered,
            non_finite: std::cell::Cell::new(false),
        }
    }

    fn owner(&self) -> Option<Agent> {
        self.c.instances[usize::from(self.state.0)].owner
    }

    /// Offers an event or a timer expiry to the current state; whether a rule took it.
    fn offer(
        &mut self,
        c: &Compiled,
        src: Source,
        offer: Offer,
        measure: Option<&dyn Measure>,
    ) -> bool {
        let inst = &c.instances[usize::from(self.state.0)];
        let decl = &c.states[inst.decl];
        let agent = match offer {
            Offer::One(a) => Some(a),
            Offer::Both | Offer::Timer => None,
        };
        let me = if decl.per_fencer { inst.owner } else { agent };
        self.offered = match src {
            Source::Event(e) => self.arrival[usize::from(e.0)],
            Source::Timer(_) => [Event::NONE; 2],
        };
        for rule in &decl.rules {
            if rule.source != Some(src) || rule.both != (offer == Offer::Both) {
                continue;
            }
            if let (Some(by), Some(a)) = (rule.by, agent)
                && by.resolve(me) != a
            {
                continue;
            }
            if let Some(g) = &rule.guard {
                let cx = self.cx(me, measure);
                let holds = g.truth(&cx);
                let bad = cx.non_finite.get();
                self.draws = cx.draws.get();
                if bad {
                    self.fault(
                        || format!("the guard `{}` in state `{}`", rule.guard_text, inst.name),
                        NonFiniteKind::Condition,
                        me,
                        0.0,
                    );
                }
                if !holds {
                    continue;
                }
            }
            self.take(c, rule, me);
            self.offered = [Event::NONE; 2];
            return true;
        }
        self.offered = [Event::NONE; 2];
        false
    }

    /// The first `when` rule of the current state that holds, if any, is taken.
    fn whens(&mut self, c: &Compiled, measure: Option<&dyn Measure>) {
        let inst = &c.instances[usize::from(self.state.0)];
        let decl = &c.states[inst.decl];
        let owner = self.owner();
        for rule in &decl.rules {
            let Some(when) = &rule.when else { continue };
            let candidates: [Option<Agent>; 2] = if rule.for_each {
                [Some(Agent::Left), Some(Agent::Right)]
            } else {
                [owner, None]
            };
            let tries = if rule.for_each { 2 } else { 1 };
            for me in candidates.iter().take(tries).copied() {
                let cx = self.cx(me, measure);
                let cond = when.truth(&cx);
                let bad_when = cx.non_finite.replace(false);
                // The guard only once the condition holds: a draw in it is made only then.
                let holds = cond && rule.guard.as_ref().is_none_or(|g| g.truth(&cx));
                let bad_guard = cx.non_finite.get();
                self.draws = cx.draws.get();
                if bad_when || bad_guard {
                    let (part, text) = if bad_when {
                        ("`when` condition", &rule.when_text)
                    } else {
                        ("guard", &rule.guard_text)
                    };
                    self.fault(
                        || format!("the {part} `{text}` in state `{}`", inst.name),
                        NonFiniteKind::Condition,
                        me,
                        0.0,
                    );
                }
                if holds {
                    self.take(c, rule, me);
                    return;
                }
            }
        }
    }

    fn take(&mut self, c: &Compiled, rule: &Transition, me: Option<Agent>) {
        for a in &rule.actions {
            self.act(a, me);
        }
        if let Some(t) = rule.target {
            let decl = &c.states[t.decl];
            let offset = match (decl.per_fencer, t.arg) {
                (true, Some(arg)) => arg.resolve(me).index() as u16,
                _ => 0,
            };
            self.state = StateId(decl.base + offset);
            self.entered = self.step;
            if decl.terminal && self.decided_step.is_none() {
                self.decided_step = Some(self.step);
                let extra = match c.end_after {
                    StepLength::Steps(n) => n,
                    StepLength::Param(p) => steps_of(self.params.get(p).copied().unwrap_or(0.0)),
                };
                self.end_step = Some(self.step.saturating_add(extra));
            }
        }
    }

    fn act(&mut self, a: &Effect, me: Option<Agent>) {
        match *a {
            Effect::Start(t, d) => {
                let steps = match d {
                    StepLength::Steps(n) => n,
                    StepLength::Param(p) => steps_of(self.params.get(p).copied().unwrap_or(0.0)),
                };
                self.timers[t].start(self.step, steps);
            }
            Effect::StartAfter(t, ref e) => {
                let cx = self.cx(me, None);
                let v = e.num(&cx);
                let compared_non_finite = cx.non_finite.get();
                self.draws = cx.draws.get();
                if compared_non_finite || !crate::compile::steps_in_range(v) {
                    let c = self.c.clone();
                    self.fault(
                        || format!("the duration of timer `{}`", c.timers[t]),
                        NonFiniteKind::Duration,
                        me,
                        v,
                    );
                }
                // Out of range it still starts, clamped, so the state stays well defined; the
                // engine stops at the fault.
                let steps = if v.is_finite() {
                    v.round().clamp(0.0, f64::from(crate::limits::MAX_STEPS)) as u32
                } else {
                    0
                };
                self.timers[t].start(self.step, steps);
            }
            Effect::Stop(t) => self.timers[t].stop(),
            Effect::Score(who, n) => match who {
                Whom::Both => {
                    self.scores[0] = self.scores[0].saturating_add(n);
                    self.scores[1] = self.scores[1].saturating_add(n);
                }
                Whom::One(r) => {
                    let i = r.resolve(me).index();
                    self.scores[i] = self.scores[i].saturating_add(n);
                }
            },
            Effect::Record(r) => self.recorded = r.map(|r| r.resolve(me)),
            Effect::OnGuard => self.on_guard = true,
            Effect::Var(op, i, who, ref value) => {
                let v = value.as_ref().map_or(0.0, |e| {
                    let cx = self.cx(me, None);
                    let v = e.num(&cx);
                    self.draws = cx.draws.get();
                    v
                });
                let (agents, n) = match who {
                    Whom::Both => (Agent::BOTH, 2),
                    Whom::One(r) => ([r.resolve(me); 2], 1),
                };
                for a in &agents[..n] {
                    let slot = &mut self.vars[a.index()][i];
                    *slot = match op {
                        VarOp::Add => *slot + v,
                        VarOp::Set => v,
                        VarOp::Raise => 1.0,
                        VarOp::Lower => 0.0,
                    };
                    // A counter pushed to infinity (or NaN) is an error of the rule file, as a
                    // non-finite reward term is, not a value to compare or pay.
                    let value = *slot;
                    if !value.is_finite() {
                        let c = self.c.clone();
                        self.fault(
                            || format!("variable `{}`", c.vars[i].name),
                            NonFiniteKind::Variable,
                            Some(*a),
                            value,
                        );
                    }
                }
            }
        }
    }

    fn match_rewards(&mut self, c: &Compiled) -> [f64; 2] {
        let inst = &c.instances[usize::from(self.state.0)];
        let decl = &c.states[inst.decl];
        let Some(rewards) = &decl.rewards else {
            return [0.0; 2];
        };
        let me = inst.owner;
        let cx = self.cx(me, None);
        let (a, b) = (rewards[0].num(&cx), rewards[1].num(&cx));
        self.draws = cx.draws.get();
        let paid = match (decl.rewards_relative, me) {
            (true, Some(Agent::Right)) => [b, a],
            _ => [a, b],
        };
        for agent in Agent::BOTH {
            let v = paid[agent.index()];
            if !v.is_finite() {
                self.fault(
                    || format!("the match reward of state `{}`", inst.name),
                    NonFiniteKind::MatchReward,
                    Some(agent),
                    v,
                );
            }
        }
        paid
    }

    fn make_verdict(&self) -> Verdict {
        let inst = &self.c.instances[usize::from(self.state.0)];
        let decl = &self.c.states[inst.decl];
        let (winner, cause) = if decl.terminal {
            (
                decl.winner.map(|w: FencerRef| w.resolve(inst.owner)),
                decl.cause,
            )
        } else {
            (None, None)
        };
        let ending = self.c.ending_of(inst);
        Verdict {
            step: self.step,
            state: self.state,
            decided: self.decided_step.is_some(),
            done: self.done,
            winner,
            cause,
            ending,
            decided_step: self.decided_step,
            end_step: self.end_step,
            match_reward: self.match_reward,
            score: self.scores,
            on_guard: self.on_guard,
        }
    }
}
