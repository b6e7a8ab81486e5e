//! A match: both fencers' actions in, physics, events, the referee's verdict, rewards and observations
//! out. Steps are numbered from 1; one step is `FRAME_SKIP` physics steps (0.05 s).

use std::hash::Hasher;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mjtWarning;
use piste_rules::{Agent, Event, NoiseKind, Params, Referee, RuleSet, Verdict};
use rand::Rng as _;

use crate::arena::{Arena, FRAME_SKIP};
use crate::error::SimError;
use crate::events::EventBinding;
use crate::hash::StateHasher;
use crate::model::SportModel;
use crate::observation;
use crate::rng::{self, Rng, Stream};

/// Everything a match is built from. One rule set and model are shared by every match of a batch.
/// Built by [`MatchSpec::new`] or [`MatchSpec::builder`], which check every value; the fields are
/// read through accessors, so a built spec stays valid.
#[derive(Debug, Clone)]
pub struct MatchSpec {
    rules: Arc<RuleSet>,
    params: Params,
    model: Arc<SportModel>,
    binding: Arc<EventBinding>,
    random_init: f64,
    drift: Option<Drift>,
    time_limit: f64,
    step_cap: u32,
    rules_seed: Option<u64>,
    /// The rules' `start turn`, resolved under the parameters; `None` where they declare none.
    turn: Option<crate::start::Turn>,
}

/// Start noise that accumulates: once a match has taken more than `after_steps` steps in all, every
/// episode start adds U(-qpos, qpos) to each joint position and U(-qvel, qvel) to each joint
/// velocity of the start state kept from the episode before, so the start drifts as a random walk
/// over the episodes. Off by default; what a test loop that adds noise to its initial state in place
/// does. The draws come from each episode's own start-noise stream, so the walk is the same for the
/// same seeds and the same episode lengths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    pub qpos: f64,
    pub qvel: f64,
    pub after_steps: u64,
}

/// The default episode cap is this many times the rules' time limit.
pub const STEP_CAP_FACTOR: u32 = 100;

/// The time limit, in steps, of rules that declare no `time_limit` parameter (a sport's rules
/// declare one: foil's is 600 steps, 30 s). The observation's time feature divides by it.
pub const DEFAULT_TIME_LIMIT: f64 = 600.0;

/// A [`MatchSpec`] under construction; `build` checks it. Defaults: `random_init` 0 (every episode
/// starts from the same pose), `step_cap` `STEP_CAP_FACTOR` times the time limit.
#[derive(Debug, Clone)]
pub struct MatchSpecBuilder {
    rules: Arc<RuleSet>,
    params: Params,
    random_init: f64,
    drift: Option<Drift>,
    step_cap: Option<u32>,
    rules_seed: Option<u64>,
}

impl MatchSpecBuilder {
    /// Accumulating start noise (see [`Drift`]); each half-width finite, from 0 to
    /// `limits::MAX_RANDOM_INIT` (default: none).
    pub fn drift(mut self, drift: Option<Drift>) -> MatchSpecBuilder {
        self.drift = drift;
        self
    }

    /// Half-width r of the uniform start noise U(-r, r) on joint positions and velocities: finite
    /// and >= 0 (default 0: none).
    pub fn random_init(mut self, r: f64) -> MatchSpecBuilder {
        self.random_init = r;
        self
    }

    /// The hard episode cap, in steps (at least 1; default `STEP_CAP_FACTOR` times the time limit).
    pub fn step_cap(mut self, steps: u32) -> MatchSpecBuilder {
        self.step_cap = Some(steps.max(1));
        self
    }

    /// Seeds the rule file's draws (`random()`, `coin()`) apart from the match: an episode draws
    /// what the same episode under match seed `seed` would, while the physics, the start noise and
    /// the built-in players keep following the match's own seed. Default: the match's seed (see
    /// [`MatchSpec::rules_seed`]).
    pub fn rules_seed(mut self, seed: u64) -> MatchSpecBuilder {
        self.rules_seed = Some(seed);
        self
    }

    /// Checks the values, loads the sport model the rules name and binds the rules' events to it; a
    /// name the model lacks is an error now, not in the step loop.
    pub fn build(self) -> Result<MatchSpec, SimError> {
        let random_init = self.random_init;
        if !(random_init.is_finite()
            && (0.0..=crate::limits::MAX_RANDOM_INIT).contains(&random_init))
        {
            return Err(SimError::RandomInit { value: random_init });
        }
        for value in self.drift.iter().flat_map(|d| [d.qpos, d.qvel]) {
            if !(value.is_finite() && (0.0..=crate::limits::MAX_RANDOM_INIT).contains(&value)) {
                return Err(SimError::RandomInit { value });
            }
        }
        let model = SportModel::for_rules(&self.rules)?;
        let binding = Arc::new(EventBinding::bind(&self.rules, &model)?);
        let turn = crate::start::Turn::resolve(&self.rules, &self.params, &model)?;
        let time_limit = self
            .params
            .get("time_limit")
            .filter(|t| *t > 0.0)
            .unwrap_or(DEFAULT_TIME_LIMIT);
        let step_cap = self.step_cap.unwrap_or_else(|| {
            (time_limit * f64::from(STEP_CAP_FACTOR)).min(f64::from(u32::MAX)) as u32
        });
        Ok(MatchSpec {
            rules: self.rules,
            params: self.params,
            model,
            binding,
            random_init,
            drift: self.drift,
            time_limit,
            step_cap,
            rules_seed: self.rules_seed,
            turn,
        })
    }
}

impl MatchSpec {
    /// A spec to build from the rules and their resolved parameters, with the documented defaults.
    pub fn builder(rules: Arc<RuleSet>, params: Params) -> MatchSpecBuilder {
        MatchSpecBuilder {
            rules,
            params,
            random_init: 0.0,
            drift: None,
            step_cap: None,
            rules_seed: None,
        }
    }

    /// `builder(rules, params).random_init(random_init).build()`.
    pub fn new(
        rules: Arc<RuleSet>,
        params: Params,
        random_init: f64,
    ) -> Result<MatchSpec, SimError> {
        MatchSpec::builder(rules, params)
            .random_init(random_init)
            .build()
    }

    /// The same spec with another episode cap (at least 1 step).
    pub fn with_step_cap(mut self, steps: u32) -> MatchSpec {
        self.step_cap = steps.max(1);
        self
    }

    /// The compiled rules.
    pub fn rules(&self) -> &Arc<RuleSet> {
        &self.rules
    }

    /// The rules' parameters, overrides applied.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The sport's MuJoCo model, shared by every match built from this spec.
    pub fn model(&self) -> &Arc<SportModel> {
        &self.model
    }

    /// The rules' events bound to the model's ids.
    pub fn binding(&self) -> &Arc<EventBinding> {
        &self.binding
    }

    /// Half-width r of the uniform start noise U(-r, r) on joint positions and velocities (0: none).
    pub fn random_init(&self) -> f64 {
        self.random_init
    }

    /// The accumulating start noise, if any.
    pub fn drift(&self) -> Option<Drift> {
        self.drift
    }

    /// The seed of the rule file's draws, where it is not the match's own: episode `e` of env `i`
    /// draws from `piste_rules::draw_key(rules_seed, i, e)` instead of `draw_key(seed, i, e)`, so
    /// varying it varies only what `random()` and `coin()` give (`piste rules run --seed R` draws
    /// what episode 0 of env 0 draws under rules seed R). `None`, the default, keeps every digest.
    pub fn rules_seed(&self) -> Option<u64> {
        self.rules_seed
    }

    /// The same spec with the rule file's draws seeded by `seed` (or, with `None`, by the match's).
    pub fn with_rules_seed(mut self, seed: Option<u64>) -> MatchSpec {
        self.rules_seed = seed;
        self
    }

    /// The hard episode cap, in steps: an episode the rules have not ended by then ends as truncated,
    /// with cause `step_cap`, so no rule file can run an episode forever.
    pub fn step_cap(&self) -> u32 {
        self.step_cap
    }

    /// The rules' `time_limit` parameter, in steps (`DEFAULT_TIME_LIMIT` where they declare none):
    /// what the observation's time feature divides by.
    pub fn time_limit(&self) -> f64 {
        self.time_limit
    }
}

/// Why an episode ended outside the rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// MuJoCo flagged a bad or non-finite state; the episode ends here rather than silently resetting.
    PhysicsDivergence,
    /// The episode reached `MatchSpec::step_cap` undecided; it ends truncated, not terminated.
    StepCap,
}

impl Fault {
    pub fn name(self) -> &'static str {
        match self {
            Fault::PhysicsDivergence => "physics_divergence",
            Fault::StepCap => "step_cap",
        }
    }
}

/// Where a match stands after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub verdict: Verdict,
    /// Set when the physics ended the episode.
    pub fault: Option<Fault>,
}

impl Outcome {
    /// The episode is over: the referee finished its terminal state's extra steps, or the physics failed.
    pub fn terminated(&self) -> bool {
        self.verdict.done || self.fault.is_some()
    }

    /// The episode was cut by the engine's step cap rather than ended by the rules or the physics
    /// (`terminated()` is true too: the episode is over either way).
    pub fn truncated(&self) -> bool {
        self.fault == Some(Fault::StepCap)
    }
}

/// One match.
pub struct Match {
    spec: MatchSpec,
    arena: Arena,
    /// Everything dynamic besides the physics; a snapshot copies it whole.
    p: Progress,
    events: Vec<Event>,
    /// Scratch for a start pose (joint positions then velocities), so a reset allocates nothing.
    pose: Vec<f64>,
}

/// A match's dynamic state outside MuJoCo's data.
#[derive(Debug, Clone)]
struct Progress {
    referee: Referee,
    seed: u64,
    env_index: u64,
    episode: u64,
    noise_rng: Rng,
    /// This episode's `start turn`, in radians (0 where the rules declare none).
    turn: f64,
    step: u32,
    /// Steps taken over every episode of this match (what `Drift::after_steps` counts).
    total_steps: u64,
    /// The accumulated start offsets of `Drift`: per player, joint positions then velocities
    /// (`Layout::joint_sizes`; fencing: 2 x the action size).
    drift: [Vec<f64>; 2],
    /// Per player, the controls of the last step (the action size).
    controls: [Vec<f64>; 2],
    /// Per player, the observation (the observation size).
    obs: [Vec<f32>; 2],
    outcome: Outcome,
}

impl std::fmt::Debug for Match {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Match")
            .field("sport", &self.spec.model.sport)
            .field("step", &self.p.step)
            .finish_non_exhaustive()
    }
}

/// A complete copy of a match's dynamic state: restoring it continues bit for bit.
#[derive(Debug, Clone)]
pub struct Snapshot {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    act: Vec<f64>,
    warmstart: Vec<f64>,
    ctrl: Vec<f64>,
    time: f64,
    progress: Progress,
}

impl Match {
    /// A match in its start state for (seed 0, env 0, episode 0).
    pub fn new(spec: MatchSpec) -> Match {
        let referee = Referee::new(&spec.rules, &spec.params);
        let verdict = referee.verdict();
        let arena = Arena::new(spec.model.clone());
        let (nj, no) = (spec.model.action_size(), spec.model.obs_size());
        // A player's pose: its position coordinates then its velocity coordinates (fencing: 10 + 10).
        let (nq, nv) = spec.model.layout.joint_sizes();
        let mut m = Match {
            arena,
            p: Progress {
                referee,
                seed: 0,
                env_index: 0,
                episode: 0,
                noise_rng: rng::episode_rng(0, 0, 0, Stream::StartNoise),
                turn: 0.0,
                step: 0,
                total_steps: 0,
                drift: [vec![0.0; nq + nv], vec![0.0; nq + nv]],
                controls: [vec![0.0; nj], vec![0.0; nj]],
                obs: [vec![0.0; no], vec![0.0; no]],
                outcome: Outcome {
                    verdict,
                    fault: None,
                },
            },
            events: Vec::with_capacity(16),
            pose: vec![0.0; nq + nv],
            spec,
        };
        m.reset_episode(0, 0, 0);
        m
    }

    pub fn spec(&self) -> &MatchSpec {
        &self.spec
    }

    /// Seeds the rule file's draws from the next reset on (a replay re-simulates with the rules
    /// seed it recorded).
    pub(crate) fn set_rules_seed(&mut self, seed: Option<u64>) {
        self.spec.rules_seed = seed;
    }

    /// Starts episode `episode` of env `env_index` under `seed`: the start pose, fresh noise from that
    /// episode's own generator (never accumulated across resets), the referee back to its initial state.
    pub fn reset_episode(&mut self, seed: u64, env_index: u64, episode: u64) {
        self.p.seed = seed;
        self.p.env_index = env_index;
        self.p.episode = episode;
        self.p.noise_rng = rng::episode_rng(seed, env_index, episode, Stream::StartNoise);
        // The turn is the episode's first draw; rules without one draw nothing here.
        self.p.turn = match &self.spec.turn {
            Some(t) => t.draw(&mut self.p.noise_rng),
            None => 0.0,
        };
        if let Some(d) = self.spec.drift
            && self.p.total_steps > d.after_steps
        {
            let nq = self.spec.model.layout.joint_sizes().0;
            for offsets in &mut self.p.drift {
                let (q, v) = offsets.split_at_mut(nq);
                for x in q.iter_mut() {
                    *x += self.p.noise_rng.random_range(-d.qpos..=d.qpos);
                }
                for x in v.iter_mut() {
                    *x += self.p.noise_rng.random_range(-d.qvel..=d.qvel);
                }
            }
        }
        self.arena.reset();
        self.on_guard();
        // The rules' draws (`random()`, `coin()`) have their own stream per episode, keyed by the
        // rules seed where one is set.
        let rules_seed = self.spec.rules_seed.unwrap_or(seed);
        self.p
            .referee
            .seed_draws(piste_rules::draw_key(rules_seed, env_index, episode));
        self.p.referee.reset();
        self.p.step = 0;
        for c in &mut self.p.controls {
            c.fill(0.0);
        }
        self.p.outcome = Outcome {
            verdict: self.p.referee.verdict(),
            fault: None,
        };
        self.write_observations();
    }

    /// The next episode of the same env: what an automatic reset does.
    pub fn reset_next(&mut self) {
        self.reset_episode(self.p.seed, self.p.env_index, self.p.episode + 1);
    }

    /// Both players to the start pose plus the start noise: a fencer's on-guard pose (every joint at
    /// 0, at rest), or a model file's own start (`Layout::home`: the bodies where the file places
    /// them, at rest), turned by the episode's `start turn` where the rules declare one.
    fn on_guard(&mut self) {
        let r = self.spec.random_init;
        let nq = self.spec.model.layout.joint_sizes().0;
        let normal = self.spec.rules.start().velocity_noise == NoiseKind::Normal;
        for agent in 0..2 {
            // Positions then velocities, drawn in that order.
            self.pose.copy_from_slice(&self.p.drift[agent]);
            if r > 0.0 {
                // Without drift the offsets are 0 and the noise is assigned as it always was.
                let drifts = self.spec.drift.is_some();
                for (i, x) in self.pose.iter_mut().enumerate() {
                    let u = if normal && i >= nq {
                        r * crate::start::standard_normal(&mut self.p.noise_rng)
                    } else {
                        self.p.noise_rng.random_range(-r..=r)
                    };
                    *x = if drifts { *x + u } else { u };
                }
            }
            if let Some(home) = &self.spec.model.layout.home {
                let home = &home[agent];
                // Under a `start turn` the root's place and orientation are the file's turned; the
                // noise stays in world axes, added after the placing, as RoboSumo adds it.
                let turned = self.spec.turn.as_ref().map(|t| {
                    let f = t.roots[agent];
                    (f, crate::start::turn_root(&home[f..f + 7], self.p.turn))
                });
                for (i, (x, h)) in self.pose[..nq].iter_mut().zip(home).enumerate() {
                    *x += match turned {
                        Some((f, t)) if (f..f + 7).contains(&i) => t[i - f],
                        _ => *h,
                    };
                }
            }
            let (q, v) = self.pose.split_at(nq);
            self.arena.set_joint_state(agent, q, v);
        }
        self.arena.data_mut().qacc_warmstart_mut().fill(0.0);
    }

    /// One step. Actions are the players' controls (`SportModel::action_size` each; fencing: 10): a wrong length or a non-finite value is
    /// refused and nothing is stepped; values outside the control range are clamped to it.
    pub fn step(&mut self, left: &[f64], right: &[f64]) -> Result<&Outcome, SimError> {
        self.check_action("left", left)?;
        self.check_action("right", right)?;
        if self.p.outcome.terminated() {
            return Err(SimError::EpisodeOver);
        }
        self.step_unchecked([left, right]);
        if let Some(nf) = self.non_finite() {
            return Err(SimError::NonFinite {
                rules: self.spec.rules.root_name().to_string(),
                env: None,
                detail: nf.clone(),
            });
        }
        Ok(&self.p.outcome)
    }

    fn check_action(&self, who: &str, action: &[f64]) -> Result<(), SimError> {
        let expected = self.spec.model.action_size();
        if action.len() != expected {
            return Err(SimError::ActionShape {
                who: who.to_string(),
                expected,
                got: action.len(),
                sport: self.spec.model.sport.clone(),
            });
        }
        if let Some((index, value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SimError::ActionNotFinite {
                who: who.to_string(),
                index,
                value: *value,
            });
        }
        Ok(())
    }

    /// The step itself, for callers that validated the actions (a batch validates all envs first).
    pub(crate) fn step_unchecked(&mut self, actions: [&[f64]; 2]) {
        for (agent, action) in actions.iter().enumerate() {
            let ids = &self.spec.model.layout.players[agent];
            for ((c, [lo, hi]), a) in self.p.controls[agent]
                .iter_mut()
                .zip(&ids.ctrl_range)
                .zip(*action)
            {
                *c = a.clamp(*lo, *hi);
            }
        }
        self.arena
            .set_controls([&self.p.controls[0], &self.p.controls[1]]);
        let warnings_before = self.warning_count();
        let mut seen = self.spec.binding.empty_seen();
        let mut fault = None;
        let per_step = self.spec.rules.contacts_per_step();
        for sub in 0..FRAME_SKIP {
            self.arena.physics_step();
            // Contacts are examined after every substep, so a touch shorter than one step still
            // counts; rules that say `contacts per step` see only the last substep's.
            if !per_step || sub + 1 == FRAME_SKIP {
                self.spec
                    .binding
                    .scan_contacts(self.arena.data(), sub as u8, &mut seen);
            }
            if self.warning_count() != warnings_before || !self.state_finite() {
                fault = Some(Fault::PhysicsDivergence);
                break;
            }
        }
        self.p.step += 1;
        self.p.total_steps += 1;
        self.events.clear();
        self.spec.binding.events_into(&seen, &mut self.events);
        let verdict = {
            let measure = crate::events::Measurements::new(
                &self.spec.binding,
                self.arena.data(),
                &self.p.controls,
            );
            self.p.referee.step(&self.events, Some(&measure))
        };
        if fault.is_none() && !verdict.done && self.p.step >= self.spec.step_cap {
            fault = Some(Fault::StepCap);
        }
        if verdict.on_guard && !verdict.done && fault.is_none() {
            self.on_guard();
        }
        self.p.outcome = Outcome { verdict, fault };
        self.write_observations();
    }

    /// The events the engine reported to the referee on the last step (contacts, in event order),
    /// each with the substep of its first contact; the referee adds its conditions itself.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The first rule value of this episode that came out NaN or infinite (see `SimError::NonFinite`).
    pub fn non_finite(&self) -> Option<&piste_rules::NonFinite> {
        self.p.referee.non_finite()
    }

    fn warning_count(&self) -> i64 {
        let w = &self.arena.data().ffi().warning;
        [
            mjtWarning::mjWARN_BADQACC,
            mjtWarning::mjWARN_BADQVEL,
            mjtWarning::mjWARN_BADQPOS,
            mjtWarning::mjWARN_BADCTRL,
        ]
        .iter()
        .map(|k| i64::from(w[*k as usize].number))
        .sum()
    }

    fn state_finite(&self) -> bool {
        let d = self.arena.data();
        d.qpos()
            .iter()
            .chain(d.qvel().iter())
            .all(|x| x.is_finite())
    }

    fn write_observations(&mut self) {
        let time = f64::from(self.p.step) / self.spec.time_limit();
        let [a, b] = &mut self.p.obs;
        observation::write(
            &self.spec.model.mj,
            self.arena.data(),
            &self.spec.model.layout,
            time,
            [a.as_mut_slice(), b.as_mut_slice()],
        );
    }

    /// A player's observation (`SportModel::obs_size` values, its own frame; fencing: 60).
    pub fn observation(&self, agent: Agent) -> &[f32] {
        &self.p.obs[agent.index()]
    }

    /// This step's reward of a fencer: its match reward plus its weighted shaped terms.
    pub fn reward(&self, agent: Agent) -> f64 {
        self.p.referee.reward(agent)
    }

    /// This step's weighted shaped terms of a fencer, in the rule file's order.
    pub fn term_values(&self, agent: Agent) -> &[f64] {
        self.p.referee.term_values(agent)
    }

    pub fn outcome(&self) -> &Outcome {
        &self.p.outcome
    }

    /// Steps taken in this episode.
    pub fn step_count(&self) -> u32 {
        self.p.step
    }

    pub fn episode(&self) -> u64 {
        self.p.episode
    }

    pub fn env_index(&self) -> u64 {
        self.p.env_index
    }

    pub fn seed(&self) -> u64 {
        self.p.seed
    }

    /// The controls applied in the last step, after clamping.
    pub fn controls(&self) -> &[Vec<f64>; 2] {
        &self.p.controls
    }

    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// Mutable physics access (tests and tools that pose the fencers); observations are rewritten.
    /// One value per position and velocity coordinate each (`Layout::joint_sizes`; fencing: 10 and
    /// 10), as `Arena::set_joint_state` takes them.
    pub fn set_joint_state(&mut self, agent: Agent, positions: &[f64], velocities: &[f64]) {
        self.arena
            .set_joint_state(agent.index(), positions, velocities);
        self.write_observations();
    }

    /// A 64-bit digest of the whole dynamic state: qpos, qvel, act, the solver's warm start and time,
    /// the referee's state and timers, the start-noise generator's state, and the parameters the match
    /// runs under. (An in-engine opponent's generator belongs to the opponent, not to the match, so a
    /// replay of its recorded controls re-simulates to the same hash.)
    pub fn state_hash(&self) -> u64 {
        let mut h = self.physics_and_referee_hash();
        h.write_u128(rng::rng_state(&self.p.noise_rng));
        for (_, v) in self.spec.params.iter() {
            h.f64s(&[v]);
        }
        h.write_u64(self.p.seed);
        h.write_u64(self.p.env_index);
        h.write_u64(self.p.episode);
        h.write_u32(self.p.step);
        h.finish()
    }

    /// The hasher fed with what both hashes begin with: the physics state and the referee's.
    fn physics_and_referee_hash(&self) -> StateHasher {
        let mut h = StateHasher::default();
        let d = self.arena.data();
        h.f64s(d.qpos());
        h.f64s(d.qvel());
        h.f64s(d.act());
        h.f64s(d.qacc_warmstart());
        h.f64s(&[d.ffi().time]);
        self.p.referee.hash_state(&mut h);
        h
    }

    /// The state hash without the match's identity (seed, env index, episode, start-noise stream):
    /// two matches that ended in the same state hash alike, so the count of distinct final play
    /// hashes is the count of distinct matches an evaluation played.
    pub fn play_hash(&self) -> u64 {
        let mut h = self.physics_and_referee_hash();
        for (_, v) in self.spec.params.iter() {
            h.f64s(&[v]);
        }
        h.write_u32(self.p.step);
        h.finish()
    }

    /// Drops the solver's warm start: the state stays, but the next step's solver starts cold. Tests
    /// use it as the negative control that shows the warm start is part of the state.
    pub fn clear_warm_start(&mut self) {
        self.arena.data_mut().qacc_warmstart_mut().fill(0.0);
    }

    pub fn snapshot(&self) -> Snapshot {
        let d = self.arena.data();
        Snapshot {
            qpos: d.qpos().to_vec(),
            qvel: d.qvel().to_vec(),
            act: d.act().to_vec(),
            warmstart: d.qacc_warmstart().to_vec(),
            ctrl: d.ctrl().to_vec(),
            time: d.ffi().time,
            progress: self.p.clone(),
        }
    }

    pub fn restore(&mut self, s: &Snapshot) {
        let d = self.arena.data_mut();
        d.qpos_mut().copy_from_slice(&s.qpos);
        d.qvel_mut().copy_from_slice(&s.qvel);
        d.act_mut().copy_from_slice(&s.act);
        d.qacc_warmstart_mut().copy_from_slice(&s.warmstart);
        d.ctrl_mut().copy_from_slice(&s.ctrl);
        // SAFETY: writing a plain field of this data.
        unsafe { d.ffi_mut().time = s.time };
        self.p = s.progress.clone();
        self.arena.forward();
    }
}
