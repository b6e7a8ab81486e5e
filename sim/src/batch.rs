//! A batch of matches sharing one model, stepped together on a thread pool. Results go into contiguous
//! buffers the caller owns; nothing is allocated per step. Each env's results depend only on its own
//! seed and actions: not on the number of threads, the batch size, or which thread finishes first.

use std::path::PathBuf;
use std::sync::Arc;

use piste_rules::Agent;
use rayon::prelude::*;

use crate::contest::{Match, MatchSpec};
use crate::error::SimError;
use crate::model::SportModel;
use crate::opponent::{Policy, PolicyState};
use crate::replay::Recorder;
use crate::rng::{self, Stream};

/// Who plays a side of every match in the batch.
#[derive(Debug, Clone)]
pub enum Player {
    /// The caller's actions (a learner).
    External,
    /// A policy run inside the engine.
    Policy(Arc<dyn Policy>),
}

impl Player {
    pub fn name(&self) -> &str {
        match self {
            Player::External => "learner",
            Player::Policy(p) => p.name(),
        }
    }

    /// Whether this player can play a side of `model` (a learner plays any: its actions are
    /// checked each step).
    pub fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        match self {
            Player::External => Ok(()),
            Player::Policy(p) => p.check_fits(model),
        }
    }

    /// This player as it plays a side of `model`: refused where it does not fit (`check_fits`), made
    /// for the model where the policy depends on it (`Policy::for_model`: `random` draws from the
    /// model's control ranges), else itself, the same policy object.
    pub fn fitted(self, model: &SportModel) -> Result<Player, SimError> {
        self.check_fits(model)?;
        Ok(match &self {
            Player::Policy(p) => p.for_model(model).map_or(self, Player::Policy),
            Player::External => self,
        })
    }
}

/// One env's facts after a step, laid out for a zero-copy view from Python.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnvInfo {
    /// The referee's state id (names from the rule set).
    pub state: u32,
    /// The cause id of the outcome, or -1 while undecided; -2 for a physics divergence, -3 for the
    /// engine's step cap.
    pub cause: i32,
    /// 0 left, 1 right, -1 none.
    pub winner: i32,
    /// Step of the first decisive event, or -1.
    pub decided_step: i32,
    /// The episode's last step once known, or -1.
    pub end_step: i32,
    /// Steps taken in the episode that this step belongs to.
    pub episode_length: u32,
    /// Touches scored, per fencer.
    pub score: [u32; 2],
    /// Sum of each fencer's rewards over the episode this step belongs to.
    pub episode_return: [f64; 2],
    /// Which episode of this env the step belongs to.
    pub episode: u64,
    /// How the match ended, once decided: `Category::code` from the left fencer's view (names in
    /// `Category::ALL`; `Category::side_name` gives a fencer's view), or -1 while undecided.
    pub outcome: i32,
}

/// Buffers a batch step writes into: `n` envs, two players each; `obs` is the sport model's
/// observation size (`Batch::obs_size`; fencing: 60).
#[derive(Debug)]
pub struct Outputs<'a> {
    /// n x 2 x obs: each player's observation (after an automatic reset, the new episode's first).
    pub obs: &'a mut [f32],
    /// n x 2.
    pub rewards: &'a mut [f32],
    /// n: the episode ended under the rules (or by a physics fault).
    pub terminated: &'a mut [u8],
    /// n: the episode was cut by the step limit from outside the rules.
    pub truncated: &'a mut [u8],
    /// n x 2 x obs: the last observation of an episode that ended this step (other rows untouched).
    pub final_obs: &'a mut [f32],
    /// n x 2 x terms: each fencer's weighted shaped terms this step.
    pub terms: &'a mut [f32],
    /// n.
    pub info: &'a mut [EnvInfo],
}

struct Env {
    m: Match,
    /// This step's weighted shaped terms, left's then right's (2 x terms).
    terms: Vec<f32>,
    players: [Player; 2],
    pending: [Option<Player>; 2],
    episode_return: [f64; 2],
    /// A replay being recorded, written to its path when the episode ends.
    recording: Option<(Recorder, PathBuf)>,
    /// A pending request to record the next episode (rules path for the header, output path).
    record_next: Option<(String, PathBuf)>,
    /// The last replay write's error, reported by `take_record_errors`.
    record_error: Option<SimError>,
    /// A rule value that came out NaN or infinite this step (kept past an automatic reset).
    rule_error: Option<piste_rules::NonFinite>,
    /// An in-engine player's non-finite action this step: (side, action index, value, step).
    player_error: Option<(Agent, usize, f64, u32)>,
}

/// What a batch is built from: [`BatchSpec::new`] with the match spec and both sides' players,
/// then the settings that differ from their defaults. `Batch::new` checks them.
#[derive(Debug, Clone)]
pub struct BatchSpec {
    spec: MatchSpec,
    players: [Player; 2],
    n_envs: usize,
    threads: usize,
    max_episode_steps: Option<u32>,
    auto_reset: bool,
}

impl BatchSpec {
    /// One env on one thread, no step limit beyond the rules', no auto-reset.
    pub fn new(spec: MatchSpec, players: [Player; 2]) -> BatchSpec {
        BatchSpec {
            spec,
            players,
            n_envs: 1,
            threads: 1,
            max_episode_steps: None,
            auto_reset: false,
        }
    }

    /// How many matches the batch steps together (default 1).
    pub fn n_envs(mut self, n: usize) -> BatchSpec {
        self.n_envs = n;
        self
    }

    /// How many threads step them (default 1; the results do not depend on it).
    pub fn threads(mut self, n: usize) -> BatchSpec {
        self.threads = n;
        self
    }

    /// A step limit from outside the rules: an episode reaching it is truncated (default None).
    pub fn max_episode_steps(mut self, steps: Option<u32>) -> BatchSpec {
        self.max_episode_steps = steps;
        self
    }

    /// Reset finished envs within the step (what a VecEnv does); off (the default), they wait for
    /// `reset_env`.
    pub fn auto_reset(mut self, on: bool) -> BatchSpec {
        self.auto_reset = on;
        self
    }
}

/// A share's scratch rows for its in-engine policies, allocated once: `share` rows of the
/// observation size and of the action size.
struct Scratch {
    obs: Vec<f32>,
    act: Vec<f64>,
}

/// N matches stepped together.
pub struct Batch {
    envs: Vec<Env>,
    /// Each side's policy state per env (kept apart from the envs so a share's rows are contiguous).
    states: [Vec<PolicyState>; 2],
    scratch: Vec<Scratch>,
    share: usize,
    pool: Option<crate::pool::Pool>,
    n_terms: usize,
    /// The sport model's observation and action sizes, per player.
    obs_size: usize,
    action_size: usize,
    max_episode_steps: Option<u32>,
    auto_reset: bool,
}

impl std::fmt::Debug for Batch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Batch")
            .field("n_envs", &self.envs.len())
            .finish_non_exhaustive()
    }
}

impl Batch {
    pub fn new(b: BatchSpec) -> Result<Batch, SimError> {
        if b.n_envs == 0 {
            return Err(SimError::NoEnvs);
        }
        if b.threads == 0 {
            return Err(SimError::NoThreads);
        }
        // Bounds and the memory estimate come before any allocation (crate::limits).
        let b = BatchSpec {
            threads: crate::limits::check_batch(b.n_envs, b.threads)?,
            ..b
        };
        let pool = if b.threads > 1 {
            Some(crate::pool::Pool::new(b.threads)?)
        } else {
            None
        };
        let [left, right] = b.players;
        let players = [left.fitted(b.spec.model())?, right.fitted(b.spec.model())?];
        let b = BatchSpec { players, ..b };
        let n_terms = b.spec.rules().reward_terms().len();
        let (obs_size, action_size) = (b.spec.model().obs_size(), b.spec.model().action_size());
        let state = |s| PolicyState {
            rng: rng::episode_rng(0, 0, 0, s),
            slot: Vec::new(),
        };
        let mut states = [
            vec![state(Stream::LeftPolicy); b.n_envs],
            vec![state(Stream::RightPolicy); b.n_envs],
        ];
        let envs = (0..b.n_envs)
            .map(|i| {
                let m = Match::new(b.spec.clone());
                let mut e = Env {
                    terms: vec![0.0; 2 * n_terms],
                    m,
                    players: b.players.clone(),
                    pending: [None, None],
                    episode_return: [0.0; 2],
                    recording: None,
                    record_next: None,
                    record_error: None,
                    rule_error: None,
                    player_error: None,
                };
                let [l, r] = &mut states;
                e.start([&mut l[i], &mut r[i]], 0, i as u64, 0);
                e
            })
            .collect();
        // One share per thread for the policies (each network sees as many observations at once as it
        // can); the physics is then spread env by env, so rayon can even out threads when some envs
        // cost more than others (contacts, resets).
        let share = b.n_envs.div_ceil(b.threads);
        let scratch = (0..b.n_envs.div_ceil(share))
            .map(|_| Scratch {
                obs: vec![0.0; share * obs_size],
                act: vec![0.0; share * action_size],
            })
            .collect();
        Ok(Batch {
            envs,
            states,
            scratch,
            share,
            pool,
            n_terms,
            obs_size,
            action_size,
            max_episode_steps: b.max_episode_steps,
            auto_reset: b.auto_reset,
        })
    }

    pub fn n_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn n_terms(&self) -> usize {
        self.n_terms
    }

    /// Values in one player's observation: the sport model's (fencing: 60).
    pub fn obs_size(&self) -> usize {
        self.obs_size
    }

    /// Values in one player's action: the sport model's motors per player (fencing: 10).
    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// Each motor's lower and upper control limits, in action order: the sport model's (fencing:
    /// [-2, 2] each).
    pub fn action_bounds(&self) -> &[[f64; 2]] {
        self.envs[0].m.spec().model().action_bounds()
    }

    /// The sport model every env plays.
    pub fn model(&self) -> &SportModel {
        self.envs[0].m.spec().model()
    }

    pub fn matches(&self) -> impl Iterator<Item = &Match> {
        self.envs.iter().map(|e| &e.m)
    }

    pub fn get(&self, env: usize) -> Option<&Match> {
        self.envs.get(env).map(|e| &e.m)
    }

    /// Who plays `side` in `env` now.
    pub fn player(&self, env: usize, side: Agent) -> &Player {
        &self.envs[env].players[side.index()]
    }

    /// Changes who plays `side` in one env, from its next reset on (never in mid-episode). A player
    /// made for another layout is refused, and one that depends on the model is made for it
    /// (`Player::fitted`): callers that give many envs one player fit it first, so the envs share
    /// one policy object (`Batch::model`).
    pub fn set_player(&mut self, env: usize, side: Agent, c: Player) -> Result<(), SimError> {
        let n = self.envs.len();
        let e = self
            .envs
            .get_mut(env)
            .ok_or(SimError::EnvOutOfRange { env, n_envs: n })?;
        let c = c.fitted(e.m.spec().model())?;
        e.pending[side.index()] = Some(c);
        Ok(())
    }

    /// Resets every env: env i starts episode 0 of (seed, i). Writes the first observations.
    pub fn reset(&mut self, seed: u64, obs: &mut [f32]) -> Result<(), SimError> {
        check_len("obs", obs, self.envs.len() * 2 * self.obs_size)?;
        let [l, r] = &mut self.states;
        for (i, (e, o)) in self
            .envs
            .iter_mut()
            .zip(obs.chunks_mut(2 * self.obs_size))
            .enumerate()
        {
            e.start([&mut l[i], &mut r[i]], seed, i as u64, 0);
            e.write_obs(o);
        }
        Ok(())
    }

    /// Resets one env to episode `episode` of (seed, env_index).
    pub fn reset_env(
        &mut self,
        env: usize,
        seed: u64,
        env_index: u64,
        episode: u64,
        obs: &mut [f32],
    ) -> Result<(), SimError> {
        check_len("obs", obs, 2 * self.obs_size)?;
        let n = self.envs.len();
        let e = self
            .envs
            .get_mut(env)
            .ok_or(SimError::EnvOutOfRange { env, n_envs: n })?;
        let [l, r] = &mut self.states;
        e.start([&mut l[env], &mut r[env]], seed, env_index, episode);
        e.write_obs(obs);
        Ok(())
    }

    /// One step of every env. `actions` is n x 2 x the action size: the rows of externally controlled sides are used,
    /// the others are filled in by their in-engine policies. Actions are checked for every env before
    /// any is stepped: a non-finite value steps nothing.
    pub fn step(&mut self, actions: &mut [f64], out: &mut Outputs<'_>) -> Result<(), SimError> {
        let n = self.envs.len();
        let (no, na) = (self.obs_size, self.action_size);
        check_len("actions", actions, n * 2 * na)?;
        check_len("obs", out.obs, n * 2 * no)?;
        check_len("final_obs", out.final_obs, n * 2 * no)?;
        check_len("rewards", out.rewards, n * 2)?;
        check_len("terminated", out.terminated, n)?;
        check_len("truncated", out.truncated, n)?;
        check_len("terms", out.terms, n * 2 * self.n_terms)?;
        check_len("info", out.info, n)?;
        for (i, (e, a)) in self.envs.iter().zip(actions.chunks(2 * na)).enumerate() {
            for side in Agent::BOTH {
                if !matches!(e.players[side.index()], Player::External) {
                    continue;
                }
                let row = &a[side.index() * na..(side.index() + 1) * na];
                if let Some((j, v)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(SimError::ActionNotFinite {
                        who: format!("env {i} {}", side_name(side)),
                        index: j,
                        value: *v,
                    });
                }
            }
        }
        let (limit, auto_reset, c) = (self.max_episode_steps, self.auto_reset, self.share);
        // One env's row of every buffer, as the parallel zip below hands it over.
        #[allow(clippy::type_complexity)]
        let step = |(e, l, r, a, obs, fin, rew, te, tr, info): (
            &mut Env,
            &mut PolicyState,
            &mut PolicyState,
            &[f64],
            &mut [f32],
            &mut [f32],
            &mut [f32],
            &mut u8,
            &mut u8,
            &mut EnvInfo,
        )| e.step([l, r], a, limit, auto_reset, obs, fin, rew, te, tr, info);
        let pool = match &mut self.pool {
            Some(p) => Some(p.get()?),
            None => None,
        };
        let [left, right] = &mut self.states;
        match pool {
            Some(pool) => pool.install(|| {
                (
                    self.envs.par_chunks(c),
                    left.par_chunks_mut(c),
                    right.par_chunks_mut(c),
                    self.scratch.par_iter_mut(),
                    actions.par_chunks_mut(c * 2 * na),
                )
                    .into_par_iter()
                    .for_each(|(envs, l, r, scratch, a)| policies(envs, [l, r], scratch, a));
                (
                    self.envs.par_iter_mut(),
                    left.par_iter_mut(),
                    right.par_iter_mut(),
                    actions.par_chunks(2 * na),
                    out.obs.par_chunks_mut(2 * no),
                    out.final_obs.par_chunks_mut(2 * no),
                    out.rewards.par_chunks_mut(2),
                    out.terminated.par_iter_mut(),
                    out.truncated.par_iter_mut(),
                    out.info.par_iter_mut(),
                )
                    .into_par_iter()
                    // One env a task: a thread that finishes early takes single envs from the other's
                    // share, so a step ends at most one env step after the first thread is done
                    // (rayon's default leaves runs of several envs that cannot be split once started).
                    .with_max_len(1)
                    .for_each(step)
            }),
            // One thread: a plain loop on the calling thread (a parallel iterator outside the pool would
            // run on rayon's global pool, on every core).
            None => {
                policies(&self.envs, [left, right], &mut self.scratch[0], actions);
                for (k, e) in self.envs.iter_mut().enumerate() {
                    let (o, a) = (k * 2 * no..(k + 1) * 2 * no, k * 2 * na..(k + 1) * 2 * na);
                    step((
                        e,
                        &mut left[k],
                        &mut right[k],
                        &actions[a],
                        &mut out.obs[o.clone()],
                        &mut out.final_obs[o],
                        &mut out.rewards[2 * k..2 * k + 2],
                        &mut out.terminated[k],
                        &mut out.truncated[k],
                        &mut out.info[k],
                    ));
                }
            }
        }
        if let Some((i, (side, index, value, step))) = self
            .envs
            .iter_mut()
            .enumerate()
            .find_map(|(i, e)| e.player_error.take().map(|p| (i, p)))
        {
            return Err(SimError::PlayerActionNotFinite {
                player: self.envs[i].players[side.index()].name().to_string(),
                side: side_name(side).to_string(),
                env: i,
                index,
                value,
                step,
            });
        }
        if let Some((i, nf)) = self
            .envs
            .iter_mut()
            .enumerate()
            .find_map(|(i, e)| e.rule_error.take().map(|nf| (i, nf)))
        {
            let rules = self.envs[i].m.spec().rules().clone();
            return Err(SimError::NonFinite {
                rules: rules.root_name().to_string(),
                env: Some(i),
                detail: nf,
            });
        }
        // Each env keeps its terms in its own row; they are gathered here, so a rule file without shaped
        // terms (an empty buffer) needs no special case in the parallel part.
        let t = 2 * self.n_terms;
        if t > 0 {
            for (e, dst) in self.envs.iter().zip(out.terms.chunks_mut(t)) {
                dst.copy_from_slice(&e.terms);
            }
        }
        Ok(())
    }

    /// Records env `env`'s next episode (from its next reset) into a replay file at `path`; the file is
    /// written atomically when the episode ends. `rules_path` is stored in the replay's header.
    pub fn record_next_episode(
        &mut self,
        env: usize,
        rules_path: &str,
        path: PathBuf,
    ) -> Result<(), SimError> {
        let n = self.envs.len();
        let e = self
            .envs
            .get_mut(env)
            .ok_or(SimError::EnvOutOfRange { env, n_envs: n })?;
        e.record_next = Some((rules_path.to_string(), path));
        Ok(())
    }

    /// Whether env `env` is recording its episode or will record its next one.
    pub fn is_recording(&self, env: usize) -> bool {
        self.envs
            .get(env)
            .is_some_and(|e| e.recording.is_some() || e.record_next.is_some())
    }

    /// Errors from writing replays since the last call.
    pub fn take_record_errors(&mut self) -> Vec<SimError> {
        self.envs
            .iter_mut()
            .filter_map(|e| e.record_error.take())
            .collect()
    }

    /// Each env's `state_hash()`.
    pub fn state_hashes(&self) -> Vec<u64> {
        self.envs.iter().map(|e| e.m.state_hash()).collect()
    }
}

impl Env {
    fn start(&mut self, states: [&mut PolicyState; 2], seed: u64, env_index: u64, episode: u64) {
        for side in 0..2 {
            if let Some(c) = self.pending[side].take() {
                self.players[side] = c;
            }
        }
        self.m.reset_episode(seed, env_index, episode);
        for (side, (state, stream)) in Agent::BOTH.into_iter().zip(
            states
                .into_iter()
                .zip([Stream::LeftPolicy, Stream::RightPolicy]),
        ) {
            state.rng = rng::episode_rng(seed, env_index, episode, stream);
            if let Player::Policy(p) = &self.players[side.index()] {
                state.slot.resize(p.state_size(), 0.0);
                p.reset(self.m.observation(side), state);
            }
        }
        self.episode_return = [0.0; 2];
        self.recording = self
            .record_next
            .take()
            .map(|(rules, path)| (Recorder::start(&self.m, &rules, 50), path));
    }

    /// Both players' observations into a row of 2 x the observation size.
    fn write_obs(&self, obs: &mut [f32]) {
        let (left, right) = obs.split_at_mut(obs.len() / 2);
        left.copy_from_slice(self.m.observation(Agent::Left));
        right.copy_from_slice(self.m.observation(Agent::Right));
    }

    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        states: [&mut PolicyState; 2],
        actions: &[f64],
        limit: Option<u32>,
        auto_reset: bool,
        obs: &mut [f32],
        final_obs: &mut [f32],
        rewards: &mut [f32],
        terminated: &mut u8,
        truncated: &mut u8,
        info: &mut EnvInfo,
    ) {
        if self.m.outcome().terminated() {
            // A finished env that waits for `reset_env` repeats its last results and steps nothing.
            *terminated = 1;
            return;
        }
        // An in-engine player (an actor file) may output NaN in some region of play: that is the
        // player's fault, named as such, and nothing is stepped (the physics would blame the rules).
        for side in Agent::BOTH {
            if matches!(self.players[side.index()], Player::External) {
                continue;
            }
            let na = actions.len() / 2;
            let row = &actions[side.index() * na..(side.index() + 1) * na];
            if let Some((j, v)) = row.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                self.player_error = Some((side, j, *v, self.m.step_count() + 1));
                *terminated = 1;
                return;
            }
        }
        let (left, right) = actions.split_at(actions.len() / 2);
        self.m.step_unchecked([left, right]);
        if let Some(nf) = self.m.non_finite() {
            self.rule_error = Some(nf.clone());
        }
        let outcome = *self.m.outcome();
        if let Some((rec, _)) = &mut self.recording {
            rec.record(&self.m);
        }
        for side in Agent::BOTH {
            let r = self.m.reward(side);
            rewards[side.index()] = r as f32;
            self.episode_return[side.index()] += r;
            let t = self.m.term_values(side);
            let n = t.len();
            for (dst, v) in self.terms[side.index() * n..(side.index() + 1) * n]
                .iter_mut()
                .zip(t)
            {
                *dst = *v as f32;
            }
        }
        let done = outcome.terminated() && !outcome.truncated();
        let cut = outcome.truncated() || (!done && limit.is_some_and(|l| self.m.step_count() >= l));
        *terminated = u8::from(done);
        *truncated = u8::from(cut);
        let v = outcome.verdict;
        *info = EnvInfo {
            state: u32::from(v.state.0),
            cause: match (outcome.fault, v.cause) {
                (Some(crate::contest::Fault::StepCap), _) => -3,
                (Some(_), _) => -2,
                (None, Some(c)) => i32::from(c.0),
                (None, None) => -1,
            },
            winner: v.winner.map_or(-1, |w| w.index() as i32),
            decided_step: v.decided_step.map_or(-1, |s| s as i32),
            end_step: v.end_step.map_or(-1, |s| s as i32),
            episode_length: self.m.step_count(),
            score: v.score,
            episode_return: self.episode_return,
            episode: self.m.episode(),
            outcome: if outcome.terminated() {
                crate::tally::classify(&outcome).code()
            } else {
                v.ending
                    .map_or(-1, |e| crate::tally::Category::of_ending(Some(e)).code())
            },
        };
        if done || cut {
            self.write_obs(final_obs);
            if let Some((rec, path)) = self.recording.take()
                && let Err(e) = rec.finish().save(&path)
            {
                self.record_error = Some(e);
            }
            if auto_reset {
                let (seed, env, episode) =
                    (self.m.seed(), self.m.env_index(), self.m.episode() + 1);
                self.start(states, seed, env, episode);
            }
        }
        self.write_obs(obs);
    }
}

/// Fills in the actions of every side played by an in-engine policy in a share of envs: each run of
/// consecutive unfinished envs that one policy plays on one side is evaluated in one call.
fn policies(
    envs: &[Env],
    states: [&mut [PolicyState]; 2],
    scratch: &mut Scratch,
    actions: &mut [f64],
) {
    let Some(first) = envs.first() else {
        return;
    };
    let (no, na) = (
        first.m.spec().model().obs_size(),
        first.m.spec().model().action_size(),
    );
    for side in Agent::BOTH {
        let s = side.index();
        fn playing(e: &Env, s: usize) -> Option<&Arc<dyn Policy>> {
            match &e.players[s] {
                Player::Policy(p) if !e.m.outcome().terminated() => Some(p),
                _ => None,
            }
        }
        let mut k = 0;
        while k < envs.len() {
            let Some(p) = playing(&envs[k], s) else {
                k += 1;
                continue;
            };
            let mut end = k + 1;
            while end < envs.len()
                && playing(&envs[end], s)
                    .is_some_and(|q| std::ptr::addr_eq(Arc::as_ptr(p), Arc::as_ptr(q)))
            {
                end += 1;
            }
            let n = end - k;
            for (row, e) in scratch.obs.chunks_exact_mut(no).zip(&envs[k..end]) {
                row.copy_from_slice(e.m.observation(side));
            }
            p.act_batch(
                &scratch.obs[..n * no],
                &mut states[s][k..end],
                &mut scratch.act[..n * na],
            );
            for (j, a) in scratch.act[..n * na].chunks_exact(na).enumerate() {
                let at = (k + j) * 2 * na + s * na;
                actions[at..at + na].copy_from_slice(a);
            }
            k = end;
        }
    }
}

fn side_name(side: Agent) -> &'static str {
    match side {
        Agent::Left => "left",
        Agent::Right => "right",
    }
}

fn check_len<T>(name: &'static str, buf: &[T], expected: usize) -> Result<(), SimError> {
    if buf.len() != expected {
        return Err(SimError::Buffer {
            name,
            expected,
            got: buf.len(),
        });
    }
    Ok(())
}
