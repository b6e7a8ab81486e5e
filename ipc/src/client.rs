//! The learner's side of the transport: attach to an engine, send requests, wait for replies.
//!
//! Results stay in shared memory: a step's reply sample is kept in a ring of the last `ring`
//! results (default 3), so the arrays viewing step t stay valid and unchanged until step t + ring
//! is received. Waiting blocks on an iceoryx2 event listener (no spinning); every [`CHECK`] without
//! a reply the client looks at the engine's node, and a dead or vanished engine is
//! [`IpcError::EngineGone`] within about that long.

use std::collections::VecDeque;
use std::mem::ManuallyDrop;
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use crate::error::{IceExt, IpcError};
use crate::meta::Meta;
use crate::names;
use crate::pages::SharedPages;
use crate::protocol::{
    ErrorCode, MAGIC, PROTOCOL_VERSION, Reply, ReplyKind, Request, RequestKind, ResultLayout,
    SECTION_ALIGN,
};

type Ipc = ipc::Service;

/// How often a waiting learner checks that the engine is alive.
pub const CHECK: Duration = Duration::from_millis(250);
/// The most results kept alive at once (the reply service lets a learner borrow 5 samples).
pub const MAX_RING: usize = 4;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn parse(s: &str) -> Result<Side, IpcError> {
        match s {
            "left" => Ok(Side::Left),
            "right" => Ok(Side::Right),
            other => Err(IpcError::Config(format!(
                "side must be \"left\" or \"right\", not {other:?}"
            ))),
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}

/// A reply sample: its header and payload live in the engine's shared memory.
pub type ReplySample = Sample<Ipc, [u64], Reply>;

pub struct Client {
    name: String,
    side: Side,
    config: Config,
    // Dropped by hand, samples first and the node last, so that the last file of the engine's
    // name can be removed after them (see `Drop`).
    node: ManuallyDrop<Node<Ipc>>,
    requests: ManuallyDrop<Publisher<Ipc, [f64], Request>>,
    replies: ManuallyDrop<Subscriber<Ipc, [u64], Reply>>,
    engine_wake: ManuallyDrop<Notifier<Ipc>>,
    wake: ManuallyDrop<Listener<Ipc>>,
    meta: Meta,
    layout: ResultLayout,
    engine_node: u128,
    ring: VecDeque<ReplySample>,
    ring_cap: usize,
    /// The reply segment mapped a second time: views read through it (see [`crate::pages`]).
    pages: Vec<Arc<SharedPages>>,
    /// The engine's step counter as of the last reply.
    step: u64,
    request: u64,
    /// Why the engine is gone, once it is.
    gone: Option<String>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("name", &self.name)
            .field("side", &self.side)
            .finish_non_exhaustive()
    }
}

impl Client {
    /// Attaches to engine `name` as the learner of `side`, waiting up to `timeout` for the engine
    /// to appear and answer. `ring` (1 to 4) results are kept alive at once.
    pub fn connect(
        name: &str,
        side: Side,
        timeout: Duration,
        ring: usize,
    ) -> Result<Client, IpcError> {
        if !(1..=MAX_RING).contains(&ring) {
            return Err(IpcError::Config(format!(
                "ring must be 1 to {MAX_RING}, not {ring}"
            )));
        }
        let deadline = Instant::now() + timeout;
        let mut config = names::config(name)?;
        // iceoryx2 waits up to this long for a service or port that another process is creating;
        // a learner's connect never waits past its own timeout for it.
        config.global.creation_timeout = config
            .global
            .creation_timeout
            .min(timeout.max(Duration::from_millis(10)));
        let node = NodeBuilder::new()
            .name(&names::node_name(&names::learner_node(side.label()))?)
            .config(&config)
            // The learner's process (Python) keeps its own signal handling.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .ice("creating the learner's node")?;
        names::restrict_global_segment(name);
        let label = side.label();
        let no_engine = || IpcError::NoEngine {
            name: name.to_string(),
            secs: timeout.as_secs_f64(),
        };
        // The engine creates its services before it listens; retry until they exist.
        let (rep, req, ev_engine, ev_side) = loop {
            let opened = (|| {
                let rep = node
                    .service_builder(&names::service_name(&names::reply_service(label)).ok()?)
                    .publish_subscribe::<[u64]>()
                    .user_header::<Reply>()
                    .payload_alignment(Alignment::new(SECTION_ALIGN)?)
                    .open()
                    .ok()?;
                let req = node
                    .service_builder(&names::service_name(&names::request_service(label)).ok()?)
                    .publish_subscribe::<[f64]>()
                    .user_header::<Request>()
                    .open()
                    .ok()?;
                let e1 = node
                    .service_builder(&names::service_name(names::ENGINE_WAKE).ok()?)
                    .event()
                    .open()
                    .ok()?;
                let e2 = node
                    .service_builder(&names::service_name(&names::wake_service(label)).ok()?)
                    .event()
                    .open()
                    .ok()?;
                Some((rep, req, e1, e2))
            })();
            if let Some(o) = opened {
                break o;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                drop(node);
                names::remove_global_segment_if_unused(name);
                return Err(no_engine());
            }
            std::thread::sleep(left.min(Duration::from_millis(50)));
        };
        let replies = rep
            .subscriber_builder()
            .buffer_size(8)
            .create()
            .ice("creating the reply subscriber")?;
        let requests = req
            .publisher_builder()
            // 64 envs of fencing's 10 controls to start with.
            .initial_max_slice_len(64 * piste_sim::FENCING_ACTION_SIZE)
            // Grows (once) to the batch's size, which is only known after the hello.
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(2)
            .create()
            .ice("creating the request publisher")?;
        let engine_wake = ev_engine
            .notifier_builder()
            .create()
            .ice("creating the learner's notifier")?;
        let wake = ev_side
            .listener_builder()
            .create()
            .ice("creating the learner's listener")?;
        let placeholder = ResultLayout::new(0, 0, 0, 0);
        let mut c = Client {
            name: name.to_string(),
            side,
            config,
            node: ManuallyDrop::new(node),
            requests: ManuallyDrop::new(requests),
            replies: ManuallyDrop::new(replies),
            engine_wake: ManuallyDrop::new(engine_wake),
            wake: ManuallyDrop::new(wake),
            meta: Meta {
                protocol: 0,
                name: name.to_string(),
                n_envs: 0,
                threads: 0,
                obs_size: 0,
                action_size: 0,
                action_low: vec![],
                action_high: vec![],
                term_names: vec![],
                state_names: vec![],
                cause_names: vec![],
                agent_names: vec![],
                players: [String::new(), String::new()],
                rules_path: String::new(),
                rules_hash: String::new(),
                time_limit: 0.0,
                step: 0,
                started: false,
                engine_node: String::new(),
                engine_pid: 0,
                layout: placeholder,
            },
            layout: placeholder,
            engine_node: 0,
            ring: VecDeque::new(),
            ring_cap: ring,
            pages: Vec::new(),
            step: 0,
            request: 0,
            gone: None,
        };
        let id = c.node.id().value();
        let mut h = c.header(RequestKind::Hello);
        h.value = id as u64;
        h.value2 = (id >> 64) as u64;
        h.seed = u64::from(std::process::id());
        let want = h.request;
        // Sent again until answered: the engine may be starting (or restarting on services this
        // learner opened before it listened), and a request sent before its subscriber existed is lost.
        let s = loop {
            c.send(h, &[])?;
            let left = deadline.saturating_duration_since(Instant::now());
            match c.wait_reply(want, Some(left.min(Duration::from_millis(250)))) {
                Ok(s) => break s,
                Err(IpcError::Iceoryx { .. }) if Instant::now() < deadline => continue,
                Err(IpcError::Iceoryx { .. }) => return Err(no_engine()),
                Err(e) => return Err(e),
            }
        };
        let bytes = payload_bytes(&s);
        let meta: Meta = serde_json::from_slice(bytes)?;
        if meta.protocol != PROTOCOL_VERSION {
            return Err(IpcError::Version {
                engine: meta.protocol,
                learner: PROTOCOL_VERSION,
            });
        }
        // The sizes come from the served sport, through the meta; the layout the learner computes
        // from them must be the engine's, section by section.
        c.layout = ResultLayout::new(
            meta.n_envs,
            meta.term_names.len(),
            meta.obs_size,
            meta.action_size,
        );
        for (section, engine, learner) in [
            ("total size", meta.layout.size, c.layout.size),
            ("observations' offset", meta.layout.obs, c.layout.obs),
            (
                "final observations' offset",
                meta.layout.final_obs,
                c.layout.final_obs,
            ),
            ("rewards' offset", meta.layout.rewards, c.layout.rewards),
            ("terms' offset", meta.layout.terms, c.layout.terms),
            (
                "terminated's offset",
                meta.layout.terminated,
                c.layout.terminated,
            ),
            (
                "truncated's offset",
                meta.layout.truncated,
                c.layout.truncated,
            ),
        ] {
            if engine != learner {
                return Err(IpcError::Layout {
                    section,
                    engine,
                    learner,
                });
            }
        }
        c.engine_node = meta
            .engine_node
            .parse()
            .map_err(|_| IpcError::NodeId(meta.engine_node.clone()))?;
        c.step = meta.step;
        c.meta = meta;
        Ok(c)
    }

    pub fn meta(&self) -> &Meta {
        &self.meta
    }

    pub fn layout(&self) -> &ResultLayout {
        &self.layout
    }

    pub fn side(&self) -> Side {
        self.side
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The engine's step counter as of the last reply (the next step is this + 1).
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Why the engine is gone, once a call has found out.
    pub fn gone(&self) -> Option<&str> {
        self.gone.as_deref()
    }

    /// The latest results (a reset's or a step's), if any.
    pub fn latest(&self) -> Option<&ReplySample> {
        self.ring.back()
    }

    /// The latest results' payload bytes (`layout().size` of them).
    pub fn latest_bytes(&self) -> Option<&[u8]> {
        self.ring.back().map(payload_bytes)
    }

    /// Where the latest results' payload lies in the learner's own mapping of the reply segment, and
    /// that mapping: a view that holds it stays readable after the client is dropped, and then reads
    /// the results as they were (see [`crate::pages`]).
    pub fn latest_view(&self) -> Option<(*const u8, Arc<SharedPages>)> {
        let bytes = self.latest_bytes()?;
        let pages = self
            .pages
            .iter()
            .find(|p| p.holds(bytes.as_ptr(), bytes.len()))?;
        Some((pages.translate(bytes.as_ptr()), Arc::clone(pages)))
    }

    /// Resets the batch (in lockstep with the other learner, if any) and waits for the first
    /// observations. A learner that re-attached to a running batch gets the current ones instead.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        timeout: Option<Duration>,
    ) -> Result<&ReplySample, IpcError> {
        let mut h = self.header(RequestKind::Reset);
        if let Some(s) = seed {
            h.has_seed = 1;
            h.seed = s;
        }
        let want = h.request;
        self.send(h, &[])?;
        let s = self.wait_reply(want, timeout)?;
        self.keep(s)
    }

    /// Sends the actions of the next step: `fill` writes `n_envs x 10` values straight into the
    /// loaned shared-memory sample. Returns the request number to wait for.
    pub fn send_step(&mut self, fill: impl FnOnce(&mut [f64])) -> Result<u64, IpcError> {
        self.check_gone()?;
        let mut h = self.header(RequestKind::Step);
        h.step = self.step + 1;
        let n = self.layout.action_len();
        let sample = self
            .requests
            .loan_slice_uninit(n)
            .ice("loaning an action sample")?;
        let mut sample = sample.write_from_fn(|_| 0.0);
        fill(sample.payload_mut());
        *sample.user_header_mut() = h;
        sample.send().ice("sending actions")?;
        self.engine_wake.notify().ice("waking the engine")?;
        Ok(h.request)
    }

    /// Waits for the results of request `request` (from [`Client::send_step`]).
    pub fn wait_step(
        &mut self,
        request: u64,
        timeout: Option<Duration>,
    ) -> Result<&ReplySample, IpcError> {
        let s = self.wait_reply(request, timeout)?;
        self.keep(s)
    }

    /// Every env's state hash.
    pub fn state_hashes(&mut self, timeout: Option<Duration>) -> Result<Vec<u64>, IpcError> {
        let h = self.header(RequestKind::Hashes);
        let want = h.request;
        self.send(h, &[])?;
        let s = self.wait_reply(want, timeout)?;
        let b = payload_bytes(&s);
        Ok(b.chunks_exact(8)
            .map(|c| u64::from_ne_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }

    /// Who plays this learner's opponent from each env's (or env `env`'s) next reset on.
    pub fn set_opponent(
        &mut self,
        opponent: &str,
        env: Option<usize>,
        timeout: Option<Duration>,
    ) -> Result<(), IpcError> {
        let mut h = self.header(RequestKind::SetOpponent);
        if opponent.len() > crate::protocol::TEXT_LEN {
            return Err(IpcError::Config(format!(
                "an opponent name or path is at most {} bytes",
                crate::protocol::TEXT_LEN
            )));
        }
        h.set_text(opponent);
        h.env = env.map_or(-1, |e| e as i64);
        let want = h.request;
        self.send(h, &[])?;
        self.wait_reply(want, timeout).map(|_| ())
    }

    /// Tells the engine this learner leaves (its side then waits for a new learner).
    pub fn detach(&mut self) {
        if self.gone.is_none() {
            let h = self.header(RequestKind::Detach);
            let _ = self.send(h, &[]);
            self.gone = Some("this learner detached".into());
        }
    }

    /// Sends any header and payload as they are: for tests of how the engine treats bad input.
    pub fn send_raw(&mut self, header: Request, payload: &[f64]) -> Result<(), IpcError> {
        self.send(header, payload)
    }

    /// A fresh request header of `kind`, numbered.
    pub fn header(&mut self, kind: RequestKind) -> Request {
        self.request += 1;
        let mut h = Request::new(kind, self.request);
        let id = self.node.id().value();
        h.value = id as u64;
        h.value2 = (id >> 64) as u64;
        h
    }

    /// Waits for the reply to request `request`, or a refusal; other replies are dropped.
    pub fn wait_reply(
        &mut self,
        request: u64,
        timeout: Option<Duration>,
    ) -> Result<ReplySample, IpcError> {
        self.check_gone()?;
        let deadline = timeout.map(|t| Instant::now() + t);
        loop {
            while let Some(s) = self.replies.receive().ice("receiving a reply")? {
                let h = *s.user_header();
                if h.magic != MAGIC || h.version != PROTOCOL_VERSION {
                    continue;
                }
                match ReplyKind::from_u32(h.kind) {
                    Some(ReplyKind::Shutdown) => {
                        return Err(self.set_gone(format!("it stopped ({})", h.text())));
                    }
                    _ if h.request != request => continue,
                    Some(ReplyKind::Error) => {
                        return Err(IpcError::Refused {
                            code: ErrorCode::from_u32(h.code),
                            message: h.text(),
                        });
                    }
                    Some(k) => {
                        if matches!(k, ReplyKind::Step | ReplyKind::Reset) {
                            self.step = h.step;
                        }
                        return Ok(s);
                    }
                    None => continue,
                }
            }
            let now = Instant::now();
            if let Some(d) = deadline
                && now >= d
            {
                return Err(IpcError::Iceoryx {
                    what: format!("waiting for the engine {:?}", self.name),
                    message: format!(
                        "no reply within {:.1} s",
                        timeout.unwrap_or_default().as_secs_f64()
                    ),
                });
            }
            let slice = deadline.map_or(CHECK, |d| d.saturating_duration_since(now).min(CHECK));
            let mut woke = false;
            self.wake
                .timed_wait(|_| woke = true, slice)
                .ice("waiting for the engine")?;
            if !woke
                && self.engine_node != 0
                && let Some(why) = self.engine_dead()
            {
                return Err(self.set_gone(why));
            }
        }
    }

    fn engine_dead(&self) -> Option<String> {
        let mut found = None;
        let listed = Node::<Ipc>::list(&self.config, |n| {
            if n.node_id().value() == self.engine_node {
                found = Some(matches!(n, NodeState::Dead(_)));
                if let NodeState::Dead(v) = n {
                    // The dead engine's segments go now: a restarted engine starts clean.
                    let _ = v.try_remove_stale_resources();
                }
                return CallbackProgression::Stop;
            }
            CallbackProgression::Continue
        });
        match (listed, found) {
            (Err(_), _) => None,
            (Ok(()), Some(false)) => None,
            (Ok(()), Some(true)) => {
                Some(format!("its process (pid {}) died", self.meta.engine_pid))
            }
            (Ok(()), None) => Some(format!(
                "its process (pid {}) is no longer there",
                self.meta.engine_pid
            )),
        }
    }

    fn set_gone(&mut self, why: String) -> IpcError {
        self.gone = Some(why.clone());
        IpcError::EngineGone {
            name: self.name.clone(),
            why,
        }
    }

    fn check_gone(&self) -> Result<(), IpcError> {
        match &self.gone {
            Some(why) => Err(IpcError::EngineGone {
                name: self.name.clone(),
                why: why.clone(),
            }),
            None => Ok(()),
        }
    }

    fn keep(&mut self, s: ReplySample) -> Result<&ReplySample, IpcError> {
        if (s.user_header().len as usize) < self.layout.size
            || payload_bytes(&s).len() < self.layout.size
        {
            return Err(IpcError::ShortSample {
                got: payload_bytes(&s).len(),
                expected: self.layout.size,
            });
        }
        let bytes = payload_bytes(&s);
        if !self
            .pages
            .iter()
            .any(|p| p.holds(bytes.as_ptr(), bytes.len()))
        {
            self.pages
                .push(Arc::new(SharedPages::alias(bytes.as_ptr())?));
        }
        if self.ring.len() == self.ring_cap {
            self.ring.pop_front();
        }
        self.ring.push_back(s);
        Ok(self.ring.back().expect("just pushed"))
    }

    fn send(&mut self, h: Request, payload: &[f64]) -> Result<(), IpcError> {
        self.check_gone()?;
        let sample = self
            .requests
            .loan_slice_uninit(payload.len())
            .ice("loaning a request sample")?;
        let mut sample = sample.write_from_fn(|k| payload[k]);
        *sample.user_header_mut() = h;
        sample.send().ice("sending a request")?;
        self.engine_wake.notify().ice("waking the engine")?;
        Ok(())
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        self.detach();
        // Views that outlive the client keep the results they show, in private memory, so that
        // nothing of iceoryx2 (ports, node, files, descriptors) has to stay for them.
        let kept: Vec<(*const u8, usize)> = self
            .ring
            .iter()
            .map(payload_bytes)
            .map(|b| (b.as_ptr(), b.len()))
            .collect();
        for p in self.pages.drain(..) {
            if Arc::strong_count(&p) > 1 {
                // On failure the views still read the engine's pages (mapped by them), only not frozen.
                let _ = p.keep_private(&kept);
            }
        }
        self.ring.clear();
        // SAFETY: each field is dropped once, here, and never used after.
        unsafe {
            ManuallyDrop::drop(&mut self.wake);
            ManuallyDrop::drop(&mut self.engine_wake);
            ManuallyDrop::drop(&mut self.replies);
            ManuallyDrop::drop(&mut self.requests);
            ManuallyDrop::drop(&mut self.node);
        }
        names::remove_global_segment_if_unused(&self.name);
    }
}

/// A reply's payload as bytes (`len` of them, capped at the sample's size).
pub fn payload_bytes(s: &ReplySample) -> &[u8] {
    let words = s.payload();
    // SAFETY: a u64 slice viewed as its bytes: same memory, alignment 1 <= 8, length x 8.
    let all = unsafe {
        std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), std::mem::size_of_val(words))
    };
    let len = (s.user_header().len as usize).min(all.len());
    &all[..len]
}
