//! The engine as its own process: a `Batch` served to learners through iceoryx2 shared memory.
//!
//! Lockstep: with every learner side attached, step t runs only when each learner side's actions for
//! step t have arrived; each side then gets its own results (its own frame, rewards, terms). A
//! request that is malformed (foreign header, wrong size, wrong step number, NaN or infinity) is
//! refused with an error reply to its sender and steps nothing. The engine waits in an iceoryx2
//! WaitSet (no spinning), wakes at least every [`TICK`] to check that its learners are alive, and
//! stops cleanly on SIGINT or SIGTERM.
//!
//! `setup` builds a server (batch, name, node, services, description), `requests` checks and answers
//! each request, `lockstep` steps or resets once every learner side has asked, `replies` writes the
//! replies.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use piste_rules::Agent;
use piste_sim::{Batch, EnvInfo};

use crate::error::{IceExt, IpcError};
use crate::meta::Meta;
use crate::names;
use crate::protocol::{ErrorCode, Reply, ReplyKind, Request, ResultLayout};

mod lockstep;
mod replies;
mod requests;
mod setup;

/// How often the engine checks that its learners are alive (a SIGKILLed learner is noticed within
/// about this long, well inside 2 s).
pub const TICK: Duration = Duration::from_millis(200);

/// What the engine does when a learner dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnLearnerDeath {
    /// Wait for a new learner on that side; the batch resumes at the same step.
    Wait,
    /// Exit with status [`EXIT_LEARNER_DIED`].
    Exit,
}

/// Exit status when no learner attached within the attach timeout.
pub const EXIT_ATTACH_TIMEOUT: i32 = 3;
/// Exit status when a learner died and `--on-learner-death exit` was given.
pub const EXIT_LEARNER_DIED: i32 = 4;

/// The server's settings (the `piste-engine` command line).
#[derive(Debug, Clone)]
pub struct ServerArgs {
    pub rules: PathBuf,
    pub n_envs: usize,
    pub threads: usize,
    pub name: String,
    pub seed: u64,
    /// "learner" or an opponent (built-in name or actor file), per side.
    pub players: [String; 2],
    pub sets: Vec<String>,
    pub random_init: f64,
    pub max_episode_steps: Option<u32>,
    /// How long to wait for every learner side's first learner.
    pub attach_timeout: Duration,
    pub on_learner_death: OnLearnerDeath,
    /// Record the first this-many episodes into this folder (`env{i:03}_{k:03}.replay`: env i, the
    /// k-th replay recorded). Each env records its episodes from the learners' first reset on, in
    /// turn, until the count is reached.
    pub record: Option<(PathBuf, usize)>,
    /// The seed of the rule file's draws apart from `seed` (`MatchSpec::rules_seed`; `None`: `seed`).
    pub rules_seed: Option<u64>,
}

/// Why the server stopped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stop {
    /// SIGINT or SIGTERM.
    Signal,
    /// No learner attached on a side within the attach timeout.
    AttachTimeout(String),
    /// A learner died and the engine was told to exit.
    LearnerDied(String),
}

impl Stop {
    pub fn exit_code(&self) -> i32 {
        match self {
            Stop::Signal => 0,
            Stop::AttachTimeout(_) => EXIT_ATTACH_TIMEOUT,
            Stop::LearnerDied(_) => EXIT_LEARNER_DIED,
        }
    }
}

type Ipc = ipc::Service;

enum Pending {
    Reset { request: u64, seed: Option<u64> },
    Step { request: u64 },
}

struct Side {
    agent: Agent,
    label: &'static str,
    learner_role: bool,
    requests: Subscriber<Ipc, [f64], Request>,
    replies: Publisher<Ipc, [u64], Reply>,
    wake: Notifier<Ipc>,
    /// The attached learner's node id and pid.
    learner: Option<(u128, u32)>,
    /// Attached and has sent nothing but its hello yet.
    fresh: bool,
    ever_attached: bool,
    pending: Option<Pending>,
    /// Why the other side's learner went, until this side's learner has been told (by the error
    /// reply to the request it waits on, or else to its next one).
    peer_gone: Option<String>,
}

/// The batch and its buffers.
struct Engine {
    batch: Batch,
    rules_path: String,
    n: usize,
    n_terms: usize,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f32>,
    terms: Vec<f32>,
    terminated: Vec<u8>,
    truncated: Vec<u8>,
    info: Vec<EnvInfo>,
    actions: Vec<f64>,
    /// Steps taken since the engine started.
    step: u64,
    started: bool,
    /// Nanoseconds of the last batch step.
    step_ns: u32,
    /// Replays asked for so far (see `ServerArgs::record`).
    recorded: usize,
}

pub struct Server {
    args: ServerArgs,
    config: Config,
    node: Node<Ipc>,
    listener: Option<Listener<Ipc>>,
    sides: [Side; 2],
    engine: Engine,
    layout: ResultLayout,
    meta: Meta,
    log: Box<dyn FnMut(&str)>,
    /// A stop decided while serving a request (a dead learner found on a hello, with `exit`).
    stop: Option<Stop>,
}

impl std::fmt::Debug for Server {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server")
            .field("name", &self.args.name)
            .finish_non_exhaustive()
    }
}

impl Server {
    /// Builds the batch and creates the engine's services. Fails if an engine of that name is alive.
    pub fn new(args: ServerArgs, log: Box<dyn FnMut(&str)>) -> Result<Server, IpcError> {
        let config = names::config(&args.name)?;
        setup::check_args(&args)?;
        let (engine, rules) = Engine::new(&args)?;
        let layout = ResultLayout::new(
            engine.n,
            engine.n_terms,
            engine.batch.obs_size(),
            engine.batch.action_size(),
        );
        setup::claim_name(&config, &args.name)?;
        let (node, listener) = setup::engine_node(&config, &args.name)?;
        let words = setup::reply_words(&layout, engine.n);
        let sides = [
            Side::open(
                &node,
                Agent::Left,
                "left",
                args.players[0] == "learner",
                words,
            )?,
            Side::open(
                &node,
                Agent::Right,
                "right",
                args.players[1] == "learner",
                words,
            )?,
        ];
        let meta = setup::describe(&args, &rules, &engine.batch, &node, layout);
        let mut server = Server {
            args,
            config,
            node,
            listener: Some(listener),
            sides,
            engine,
            layout,
            meta,
            log,
            stop: None,
        };
        server.arm_recordings();
        Ok(server)
    }

    /// Asks the envs that record nothing for their next episode, until `--record-count` replays have
    /// been asked for, and logs the replay writes that failed.
    fn arm_recordings(&mut self) {
        // Without --record nothing records, so a step costs nothing here.
        let Some((dir, count)) = &self.args.record else {
            return;
        };
        let errors: Vec<String> = self
            .engine
            .batch
            .take_record_errors()
            .iter()
            .map(|e| e.to_string())
            .collect();
        for e in errors {
            (self.log)(&format!("error: {e}"));
        }
        let e = &mut self.engine;
        for i in 0..e.n {
            if e.recorded >= *count {
                break;
            }
            if !e.batch.is_recording(i) {
                let path = dir.join(format!("env{i:03}_{:03}.replay", e.recorded));
                e.batch
                    .record_next_episode(i, &e.rules_path, path)
                    .expect("env index below n_envs");
                e.recorded += 1;
            }
        }
    }

    /// Serves until a signal, an attach timeout or (if so configured) a learner's death.
    pub fn run(&mut self) -> Result<Stop, IpcError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .ice("creating the engine's wait set")?;
        let listener = self
            .listener
            .take()
            .ok_or_else(|| IpcError::Config("a server runs once".into()))?;
        let _guard = waitset
            .attach_notification(&listener)
            .ice("attaching the listener")?;
        let start = Instant::now();
        let mut last_check = Instant::now();
        let who: Vec<&str> = self
            .sides
            .iter()
            .filter(|s| s.learner_role)
            .map(|s| s.label)
            .collect();
        self.say(&format!(
            "piste engine {:?}: {} env{} on {} thread{}, rules {}, waiting for the {} learner{}",
            self.args.name,
            self.engine.n,
            if self.engine.n == 1 { "" } else { "s" },
            self.args.threads,
            if self.args.threads == 1 { "" } else { "s" },
            self.engine.rules_path,
            who.join(" and "),
            if who.len() > 1 { "s" } else { "" }
        ));
        let stop = loop {
            let r = waitset
                .wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, TICK)
                .ice("waiting for learners")?;
            if matches!(
                r,
                WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt
            ) {
                break Stop::Signal;
            }
            let _ = listener.try_wait(|_| {});
            self.serve_requests()?;
            if let Some(stop) = self.stop.take() {
                break stop;
            }
            if last_check.elapsed() >= TICK {
                last_check = Instant::now();
                if let Some(stop) = self.check_learners() {
                    break stop;
                }
                // A learner that closed leaves its connections to the engine's ports behind until the
                // engine drops its ends: within a tick, so /dev/shm holds no trace of it.
                for s in &self.sides {
                    let _ = s.replies.update_connections();
                    let _ = s.requests.update_connections();
                }
                for s in &self.sides {
                    if s.learner_role
                        && !s.ever_attached
                        && start.elapsed() >= self.args.attach_timeout
                    {
                        let why = format!(
                            "no learner attached on the {} side within {:.1} s",
                            s.label,
                            self.args.attach_timeout.as_secs_f64()
                        );
                        return self.shutdown(Stop::AttachTimeout(why));
                    }
                }
            }
        };
        self.shutdown(stop)
    }

    fn shutdown(&mut self, stop: Stop) -> Result<Stop, IpcError> {
        let why = match &stop {
            Stop::Signal => "the engine was stopped by a signal".to_string(),
            Stop::AttachTimeout(w) | Stop::LearnerDied(w) => w.clone(),
        };
        for i in 0..2 {
            if self.sides[i].learner.is_some() {
                let _ = self.send_text(i, ReplyKind::Shutdown, 0, 0, &why);
            }
        }
        self.say(&format!(
            "piste engine {:?} stopping: {why}",
            self.args.name
        ));
        Ok(stop)
    }

    fn say(&mut self, s: &str) {
        (self.log)(s);
    }

    /// Dead learners are reported and their resources removed; gone ones are detached.
    fn check_learners(&mut self) -> Option<Stop> {
        let watched: Vec<(usize, u128, u32)> = self
            .sides
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.learner.map(|(id, pid)| (i, id, pid)))
            .collect();
        if watched.is_empty() {
            return None;
        }
        let mut state: Vec<Option<bool>> = vec![None; watched.len()]; // Some(true) alive, Some(false) dead
        let mut dead_views = Vec::new();
        let listed = Node::<Ipc>::list(&self.config, |n| {
            let id = n.node_id().value();
            if let Some(k) = watched.iter().position(|w| w.1 == id) {
                match n {
                    NodeState::Alive(_) | NodeState::Inaccessible(_) | NodeState::Undefined(_) => {
                        state[k] = Some(true)
                    }
                    NodeState::Dead(v) => {
                        state[k] = Some(false);
                        dead_views.push(v);
                    }
                }
            }
            CallbackProgression::Continue
        });
        if listed.is_err() {
            return None;
        }
        for v in dead_views {
            let _ = v.try_remove_stale_resources();
        }
        for (k, (i, _, pid)) in watched.into_iter().enumerate() {
            let label = self.sides[i].label;
            match state[k] {
                Some(true) => {}
                Some(false) => {
                    let msg = format!(
                        "the {label} learner (pid {pid}) died; its shared-memory resources were removed"
                    );
                    self.detach(i);
                    if self.args.on_learner_death == OnLearnerDeath::Exit {
                        self.say(&msg);
                        return Some(Stop::LearnerDied(msg));
                    }
                    self.say(&format!(
                        "{msg}; waiting for a new {label} learner (the batch resumes at step {})",
                        self.engine.step + 1
                    ));
                    self.tell_peer(i, &format!("the {label} learner (pid {pid}) died"));
                }
                None => {
                    self.say(&format!(
                        "the {label} learner (pid {pid}) left; waiting for a new one"
                    ));
                    self.detach(i);
                    self.tell_peer(i, &format!("the {label} learner (pid {pid}) left"));
                }
            }
        }
        None
    }

    /// Tells the other side's learner that side `i`'s learner went (`why`): at once if it waits on a
    /// request (a lockstep step or reset that can no longer run), else in reply to its next request.
    fn tell_peer(&mut self, i: usize, why: &str) {
        let j = 1 - i;
        if !self.sides[j].learner_role || self.sides[j].learner.is_none() {
            return;
        }
        let step = self.engine.step + 1;
        let msg = format!(
            "{why}; nothing was stepped (the next step is {step}); the same request waits for a new {} learner",
            self.sides[i].label
        );
        match self.sides[j].pending.take() {
            Some(Pending::Reset { request, .. } | Pending::Step { request }) => {
                if let Err(e) = self.send_text(
                    j,
                    ReplyKind::Error,
                    ErrorCode::PeerGone as u32,
                    request,
                    &msg,
                ) {
                    self.say(&format!(
                        "telling the {} learner failed: {e}",
                        self.sides[j].label
                    ));
                }
            }
            None => self.sides[j].peer_gone = Some(msg),
        }
    }

    fn detach(&mut self, i: usize) {
        let s = &mut self.sides[i];
        s.learner = None;
        s.pending = None;
        s.fresh = false;
        s.peer_gone = None;
    }

    /// The node's id (tests use it to watch the engine).
    pub fn node_id(&self) -> u128 {
        self.node.id().value()
    }
}

fn pending_request(p: &Option<Pending>) -> u64 {
    match p {
        Some(Pending::Reset { request, .. }) | Some(Pending::Step { request }) => *request,
        None => 0,
    }
}
