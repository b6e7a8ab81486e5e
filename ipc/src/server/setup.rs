//! What `Server::new` puts together, step by step: the settings checked, the batch built and reset,
//! the engine's name claimed, its node and services created, and the description a learner's hello
//! is answered with.

use std::sync::Arc;

use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use piste_rules::{Agent, RuleSet};
use piste_sim::{Batch, BatchSpec, EnvInfo, MatchSpec, Player, resolve_policy};

use super::{Engine, Ipc, ServerArgs, Side};
use crate::error::{IceExt, IpcError};
use crate::meta::Meta;
use crate::names;
use crate::protocol::{
    MIN_REPLY_BYTES, PROTOCOL_VERSION, Reply, Request, ResultLayout, SECTION_ALIGN,
};

/// Refuses settings no engine can serve (no learner side, a zero record count) and creates the
/// recording folder.
pub(super) fn check_args(args: &ServerArgs) -> Result<(), IpcError> {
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
    Ok(())
}

/// A side's player: the learner, or an opponent resolved as everywhere else.
fn player_named(name: &str, side: &'static str) -> Result<Player, IpcError> {
    if name == "learner" {
        return Ok(Player::External);
    }
    resolve_policy(name)
        .map(Player::Policy)
        .map_err(|source| IpcError::Opponent { side, source })
}

impl Engine {
    /// The batch of the settings, reset with their seed, and its buffers; the rules it plays.
    pub(super) fn new(args: &ServerArgs) -> Result<(Engine, Arc<RuleSet>), IpcError> {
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
        let (no, na) = (batch.obs_size(), batch.action_size());
        let mut obs = vec![0f32; n * 2 * no];
        batch.reset(args.seed, &mut obs)?;
        let engine = Engine {
            batch,
            rules_path: args.rules.display().to_string(),
            n,
            n_terms,
            obs,
            final_obs: vec![0.0; n * 2 * no],
            rewards: vec![0.0; n * 2],
            terms: vec![0.0; n * 2 * n_terms],
            terminated: vec![0; n],
            truncated: vec![0; n],
            info: vec![EnvInfo::default(); n],
            actions: vec![0.0; n * 2 * na],
            step: 0,
            started: false,
            step_ns: 0,
            recorded: 0,
        };
        Ok((engine, rules))
    }
}

/// Claims the engine name: an engine of this name that is alive owns it (refused, naming its pid);
/// a dead one's files are removed.
pub(super) fn claim_name(config: &Config, name: &str) -> Result<(), IpcError> {
    let mut alive = None;
    Node::<Ipc>::list(config, |state| {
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
    match alive {
        Some(pid) => Err(IpcError::Config(format!(
            "an engine named {name:?} is already running (pid {pid})"
        ))),
        None => Ok(()),
    }
}

/// The engine's node and the listener its learners wake it through.
pub(super) fn engine_node(
    config: &Config,
    name: &str,
) -> Result<(Node<Ipc>, Listener<Ipc>), IpcError> {
    let node = NodeBuilder::new()
        .name(&names::node_name(names::ENGINE_NODE)?)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<Ipc>()
        .ice("creating the engine node")?;
    names::restrict_global_segment(name);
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
    Ok((node, listener))
}

impl Side {
    /// A side's services: its learner's requests, the replies to them (`reply_words` u64 values at
    /// first) and the event that wakes its learner.
    pub(super) fn open(
        node: &Node<Ipc>,
        agent: Agent,
        label: &'static str,
        learner_role: bool,
        reply_words: usize,
    ) -> Result<Side, IpcError> {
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
                .initial_max_slice_len(reply_words)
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
    }
}

/// The u64 values a reply sample holds at first: the results, an error text or the hash list,
/// whichever is largest.
pub(super) fn reply_words(layout: &ResultLayout, n_envs: usize) -> usize {
    layout.size.max(MIN_REPLY_BYTES).max(n_envs * 8) / 8
}

/// The engine's description, as a learner's hello is answered (with the step counter of then).
pub(super) fn describe(
    args: &ServerArgs,
    rules: &RuleSet,
    batch: &Batch,
    node: &Node<Ipc>,
    layout: ResultLayout,
) -> Meta {
    Meta {
        protocol: PROTOCOL_VERSION,
        name: args.name.clone(),
        n_envs: args.n_envs,
        threads: args.threads,
        obs_size: batch.obs_size(),
        action_size: batch.action_size(),
        action_low: batch.action_bounds().iter().map(|b| b[0]).collect(),
        action_high: batch.action_bounds().iter().map(|b| b[1]).collect(),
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
    }
}
