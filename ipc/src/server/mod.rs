//! The engine as its own process: a `Batch` served to learners through iceoryx2 shared memory.
//!
//! Lockstep: with every learner side attached, step t runs only when each learner side's actions for
//! step t have arrived; each side then gets its own results (its own frame, rewards, terms). A
//! request that is malformed (foreign header, wrong size, wrong step number, NaN or infinity) is
//! refused with an error reply to its sender and steps nothing. The engine waits in an iceoryx2
//! WaitSet (no spinning), wakes at least every [`TICK`] to check that its learners are alive, and
//! stops cleanly on SIGINT or SIGTERM.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use piste_rules::Agent;
use piste_sim::{Batch, BatchSpec, EnvInfo, MatchSpec, NJ, OBS_SIZE, Player, resolve_policy};

use crate::error::{IceExt, IpcError};
use crate::meta::Meta;
use crate::names;
use crate::protocol::{
    ErrorCode, MAGIC, MIN_REPLY_BYTES, PROTOCOL_VERSION, Reply, ReplyKind, Request, RequestKind,
    ResultLayout, SECTION_ALIGN,
};

mod lockstep;
mod replies;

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

fn player_named(name: &str, side: &'static str) -> Result<Player, IpcError> {
    if name == "learner" {
        return Ok(Player::External);
    }
    resolve_policy(name)
        .map(Player::Policy)
        .map_err(|source| IpcError::Opponent { side, source })
}

impl Server {
    /// Builds the batch and creates the engine's services. Fails if an engine of that name is alive.
    pub fn new(args: ServerArgs, log: Box<dyn FnMut(&str)>) -> Result<Server, IpcError> {
        let config = names::config(&args.name)?;
        if !args.players.iter().any(|p| p == "learner") {
            return Err(IpcError::Config(
                "at least one side must be played by a learner (--left learner or --right learner)"
                    .into(),
            ));
        }
        if let Some((dir, count)) = &args.record {
            if *count == 0 {
                return Err(IpcError::Config("--record-count must be at least 1".into()));
            }
            std::fs::create_dir_all(dir)
                .map_err(|e| IpcError::Config(format!("--record {}: {e}", dir.display())))?;
        }
        let (rules, params) = piste_sim::load_rules(&args.rules, &args.sets)?;
        let spec = MatchSpec::new(rules.clone(), params, args.random_init)?
            .with_rules_seed(args.rules_seed);
        let players = [
            player_named(&args.players[0], "left")?,
            player_named(&args.players[1], "right")?,
        ];
        let mut batch = Batch::new(
            BatchSpec::new(spec, players)
                .n_envs(args.n_envs)
                .threads(args.threads)
                .max_episode_steps(args.max_episode_steps)
                .auto_reset(true),
        )?;
        let n = args.n_envs;
        let n_terms = batch.n_terms();
        let mut obs = vec![0f32; n * 2 * OBS_SIZE];
        batch.reset(args.seed, &mut obs)?;
        let layout = ResultLayout::new(n, n_terms);

        // An engine of this name that is alive owns the name; a dead one's files are removed.
        let mut alive = None;
        Node::<Ipc>::list(&config, |state| {
            match state {
                NodeState::Alive(v) => {
                    if let Some(d) = v.details()
                        && d.name().as_str() == names::ENGINE_NODE
                    {
                        alive = Some(d.process_id().value());
                    }
                }
                NodeState::Dead(v) => {
                    let _ = v.try_remove_stale_resources();
                }
                _ => {}
            }
            CallbackProgression::Continue
        })
        .ice("listing the nodes of this engine name")?;
        if let Some(pid) = alive {
            return Err(IpcError::Config(format!(
                "an engine named {:?} is already running (pid {pid})",
                args.name
            )));
        }

        let node = NodeBuilder::new()
            .name(&names::node_name(names::ENGINE_NODE)?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Ipc>()
            .ice("creating the engine node")?;
        names::restrict_global_segment(&args.name);
        let wake = node
            .service_builder(&names::service_name(names::ENGINE_WAKE)?)
            .event()
            .max_notifiers(8)
            .max_listeners(2)
            .open_or_create()
            .ice("creating the engine's wake-up event")?;
        let listener = wake
            .listener_builder()
            .create()
            .ice("creating the engine's listener")?;
        let make_side =
            |agent: Agent, label: &'static str, learner_role: bool| -> Result<Side, IpcError> {
                let req = node
                    .service_builder(&names::service_name(&names::request_service(label))?)
                    .publish_subscribe::<[f64]>()
                    .user_header::<Request>()
                    .max_publishers(4)
                    .max_subscribers(1)
                    .subscriber_max_buffer_size(8)
                    .subscriber_max_borrowed_samples(2)
                    .history_size(0)
                    .open_or_create()
                    .ice("creating a request service")?;
                let rep = node
                    .service_builder(&names::service_name(&names::reply_service(label))?)
                    .publish_subscribe::<[u64]>()
                    .user_header::<Reply>()
                    .payload_alignment(Alignment::new(SECTION_ALIGN).expect("a power of two"))
                    .max_publishers(1)
                    .max_subscribers(4)
                    .subscriber_max_buffer_size(8)
                    .subscriber_max_borrowed_samples(5)
                    .history_size(0)
                    .open_or_create()
                    .ice("creating a reply service")?;
                let ev = node
                    .service_builder(&names::service_name(&names::wake_service(label))?)
                    .event()
                    .max_notifiers(2)
                    .max_listeners(4)
                    .open_or_create()
                    .ice("creating a side's wake-up event")?;
                Ok(Side {
                    agent,
                    label,
                    learner_role,
                    requests: req
                        .subscriber_builder()
                        .buffer_size(8)
                        .create()
                        .ice("creating a request subscriber")?,
                    replies: rep
                        .publisher_builder()
                        .initial_max_slice_len(layout.size.max(MIN_REPLY_BYTES).max(n * 8) / 8)
                        .max_loaned_samples(2)
                        .create()
                        .ice("creating a reply publisher")?,
                    wake: ev
                        .notifier_builder()
                        .create()
                        .ice("creating a side's notifier")?,
                    learner: None,
                    fresh: false,
                    ever_attached: false,
                    pending: None,
                    peer_gone: None,
                })
            };
        let sides = [
            make_side(Agent::Left, "left", args.players[0] == "learner")?,
            make_side(Agent::Right, "right", args.players[1] == "learner")?,
        ];
        let meta = Meta {
            protocol: PROTOCOL_VERSION,
            name: args.name.clone(),
            n_envs: n,
            threads: args.threads,
            obs_size: OBS_SIZE,
            action_size: NJ,
            term_names: rules
                .reward_terms()
                .iter()
                .map(|t| t.name.clone())
                .collect(),
            state_names: (0..rules.state_count())
                .map(|i| rules.state_name(piste_rules::StateId(i as u16)).to_string())
                .collect(),
            cause_names: rules.causes().to_vec(),
            agent_names: rules.agent_names().iter().map(|s| s.to_string()).collect(),
            players: args.players.clone(),
            rules_path: args.rules.display().to_string(),
            rules_hash: piste_sim::to_hex(&rules.source_hash()),
            time_limit: batch
                .get(0)
                .map_or(piste_sim::DEFAULT_TIME_LIMIT, |m| m.spec().time_limit()),
            step: 0,
            started: false,
            engine_node: node.id().value().to_string(),
            engine_pid: std::process::id(),
            layout,
        };
        let engine = Engine {
            batch,
            rules_path: args.rules.display().to_string(),
            n,
            n_terms,
            obs,
            final_obs: vec![0.0; n * 2 * OBS_SIZE],
            rewards: vec![0.0; n * 2],
            terms: vec![0.0; n * 2 * n_terms],
            terminated: vec![0; n],
            truncated: vec![0; n],
            info: vec![EnvInfo::default(); n],
            actions: vec![0.0; n * 2 * NJ],
            step: 0,
            started: false,
            step_ns: 0,
            recorded: 0,
        };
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
            "piste engine {:?}: {} envs on {} threads, rules {}, waiting for the {} learner{}",
            self.args.name,
            self.engine.n,
            self.args.threads,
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

    fn serve_requests(&mut self) -> Result<(), IpcError> {
        for i in 0..2 {
            loop {
                let sample = match self.sides[i].requests.receive() {
                    Ok(Some(s)) => s,
                    Ok(None) => break,
                    Err(e) => {
                        self.say(&format!(
                            "receiving a {} request failed: {e:?}",
                            self.sides[i].label
                        ));
                        break;
                    }
                };
                let h = *sample.user_header();
                let payload = sample.payload();
                if let Err((code, msg)) = self.handle(i, &h, payload) {
                    let label = self.sides[i].label;
                    self.say(&format!("refused a {label} request: {msg}"));
                    self.send_text(i, ReplyKind::Error, code as u32, h.request, &msg)?;
                }
            }
        }
        self.advance()
    }

    fn handle(
        &mut self,
        i: usize,
        h: &Request,
        payload: &[f64],
    ) -> Result<(), (ErrorCode, String)> {
        let label = self.sides[i].label;
        if h.magic != MAGIC || h.version != PROTOCOL_VERSION {
            return Err((
                ErrorCode::Malformed,
                format!(
                    "a sample with magic {:#x} version {} (piste speaks {MAGIC:#x} version {PROTOCOL_VERSION})",
                    h.magic, h.version
                ),
            ));
        }
        let Some(kind) = RequestKind::from_u32(h.kind) else {
            return Err((
                ErrorCode::Malformed,
                format!("unknown request kind {}", h.kind),
            ));
        };
        if !self.sides[i].learner_role {
            return Err((
                ErrorCode::Config,
                format!(
                    "the {label} side is played by {}, not a learner",
                    self.args.players[i]
                ),
            ));
        }
        let id = (u128::from(h.value2) << 64) | u128::from(h.value);
        if kind == RequestKind::Hello {
            if self.sides[i].learner.is_some_and(|(other, _)| other != id) {
                // The attached learner may have died since the last check: look now.
                if let Some(stop) = self.check_learners() {
                    self.stop = Some(stop);
                    return Ok(());
                }
            }
            if let Some((other, pid)) = self.sides[i].learner
                && other != id
            {
                return Err((
                    ErrorCode::Config,
                    format!("the {label} side already has a learner (pid {pid})"),
                ));
            }
            let pid = h.seed as u32;
            let s = &mut self.sides[i];
            s.learner = Some((id, pid));
            s.fresh = true;
            s.peer_gone = None;
            s.ever_attached = true;
            s.pending = None;
            self.say(&format!("{label} learner attached (pid {pid})"));
            let mut meta = self.meta.clone();
            meta.step = self.engine.step;
            meta.started = self.engine.started;
            let json = serde_json::to_vec(&meta).expect("the description serializes");
            self.send_bytes(i, ReplyKind::Hello, h.request, &json)
                .map_err(|e| (ErrorCode::Config, e.to_string()))?;
            return Ok(());
        }
        if self.sides[i].learner.map(|l| l.0) != Some(id) {
            return Err((
                ErrorCode::Config,
                format!(
                    "a {label} request from a learner that has not attached (send hello first)"
                ),
            ));
        }
        match kind {
            RequestKind::Hello => unreachable!("handled above"),
            RequestKind::Detach => {
                self.say(&format!("{label} learner detached"));
                let pid = self.sides[i].learner.map_or(0, |l| l.1);
                self.detach(i);
                self.tell_peer(i, &format!("the {label} learner (pid {pid}) left"));
            }
            RequestKind::Hashes => {
                let hashes = self.engine.batch.state_hashes();
                let bytes: Vec<u8> = hashes.iter().flat_map(|h| h.to_ne_bytes()).collect();
                self.send_bytes(i, ReplyKind::Hashes, h.request, &bytes)
                    .map_err(|e| (ErrorCode::Config, e.to_string()))?;
            }
            RequestKind::SetOpponent => {
                let other = 1 - i;
                if self.sides[other].learner_role {
                    return Err((
                        ErrorCode::Config,
                        format!(
                            "the {} side is played by a learner; its opponent cannot be set",
                            self.sides[other].label
                        ),
                    ));
                }
                let name = h.text().ok_or((
                    ErrorCode::Malformed,
                    "the opponent name is not valid UTF-8 within 256 bytes".to_string(),
                ))?;
                if name == "learner" {
                    return Err((
                        ErrorCode::Config,
                        "a side served by an engine cannot become a learner side".to_string(),
                    ));
                }
                let c = resolve_policy(name)
                    .map(Player::Policy)
                    .map_err(|e| (ErrorCode::Config, e.to_string()))?;
                let n = self.engine.n;
                let envs: Vec<usize> = match h.env {
                    -1 => (0..n).collect(),
                    e if e >= 0 && (e as usize) < n => vec![e as usize],
                    e => {
                        return Err((
                            ErrorCode::Config,
                            format!("env {e} out of range (n_envs = {n})"),
                        ));
                    }
                };
                for e in envs {
                    let agent = self.sides[other].agent;
                    self.engine
                        .batch
                        .set_player(e, agent, c.clone())
                        .map_err(|e| (ErrorCode::Config, e.to_string()))?;
                }
                self.send_text(i, ReplyKind::Ack, 0, h.request, "")
                    .map_err(|e| (ErrorCode::Config, e.to_string()))?;
            }
            RequestKind::Reset | RequestKind::Step if self.sides[i].peer_gone.is_some() => {
                return Err((
                    ErrorCode::PeerGone,
                    self.sides[i].peer_gone.take().unwrap_or_default(),
                ));
            }
            RequestKind::Reset => {
                if self.sides[i].pending.is_some() {
                    return Err((
                        ErrorCode::Sequence,
                        format!(
                            "the {label} learner sent a reset before its previous request was answered"
                        ),
                    ));
                }
                let seed = (h.has_seed != 0).then_some(h.seed);
                if self.sides[i].fresh && self.engine.started {
                    // A re-attached learner joins the running batch: the current observations, nothing reset.
                    self.sides[i].fresh = false;
                    self.send_results(i, ReplyKind::Reset, h.request, true)
                        .map_err(|e| (ErrorCode::Config, e.to_string()))?;
                    self.say(&format!(
                        "{label} learner rejoined at step {}",
                        self.engine.step + 1
                    ));
                    return Ok(());
                }
                self.sides[i].fresh = false;
                self.sides[i].pending = Some(Pending::Reset {
                    request: h.request,
                    seed,
                });
            }
            RequestKind::Step => {
                let expected = self.engine.step + 1;
                if h.step != expected {
                    return Err((
                        ErrorCode::Sequence,
                        format!(
                            "{label} actions for step {}, but the next step is {expected}",
                            h.step
                        ),
                    ));
                }
                if self.sides[i].pending.is_some() {
                    return Err((
                        ErrorCode::Sequence,
                        format!("{label} actions for step {expected} arrived twice"),
                    ));
                }
                let want = self.engine.n * NJ;
                if payload.len() != want {
                    return Err((
                        ErrorCode::Malformed,
                        format!(
                            "{label} actions hold {} values; {} envs x {NJ} motors = {want} are needed",
                            payload.len(),
                            self.engine.n
                        ),
                    ));
                }
                if let Some((k, v)) = payload.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err((
                        ErrorCode::Action,
                        format!(
                            "env {} {label}'s action value {} is {v}; actions must be finite",
                            k / NJ,
                            k % NJ
                        ),
                    ));
                }
                let a = self.sides[i].agent.index();
                for (e, row) in payload.chunks(NJ).enumerate() {
                    self.engine.actions[e * 2 * NJ + a * NJ..e * 2 * NJ + (a + 1) * NJ]
                        .copy_from_slice(row);
                }
                self.sides[i].fresh = false;
                self.sides[i].pending = Some(Pending::Step { request: h.request });
            }
        }
        Ok(())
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
