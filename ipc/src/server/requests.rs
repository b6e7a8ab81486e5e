//! A learner's requests, one by one: the header checked, a hello attaching its learner, the
//! requests answered at once (detach, hashes, set opponent), and the resets and steps queued for
//! the lockstep (`lockstep.rs`), each refused with the reason its sender is told.

use piste_sim::{Player, resolve_policy};

use super::{Pending, Server};
use crate::error::IpcError;
use crate::protocol::{ErrorCode, MAGIC, PROTOCOL_VERSION, ReplyKind, Request, RequestKind};

/// Why a request was refused: the code and the message of the error reply its sender gets.
type Refusal = (ErrorCode, String);

/// A reply that could not be sent, as the refusal of the request it answered.
fn unsent(e: IpcError) -> Refusal {
    (ErrorCode::Config, e.to_string())
}

impl Server {
    /// Serves every request waiting on either side (a refused one gets its error reply), then
    /// steps or resets the batch if every learner side has asked.
    pub(super) fn serve_requests(&mut self) -> Result<(), IpcError> {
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

    /// One request from side `i`: only a hello comes before its learner is attached.
    fn handle(&mut self, i: usize, h: &Request, payload: &[f64]) -> Result<(), Refusal> {
        let label = self.sides[i].label;
        let kind = self.admit(i, h)?;
        let id = (u128::from(h.value2) << 64) | u128::from(h.value);
        if kind == RequestKind::Hello {
            return self.hello(i, h, id);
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
                Ok(())
            }
            RequestKind::Hashes => {
                let hashes = self.engine.batch.state_hashes();
                let bytes: Vec<u8> = hashes.iter().flat_map(|h| h.to_ne_bytes()).collect();
                self.send_bytes(i, ReplyKind::Hashes, h.request, &bytes)
                    .map_err(unsent)
            }
            RequestKind::SetOpponent => self.set_opponent(i, h),
            RequestKind::Reset | RequestKind::Step if self.sides[i].peer_gone.is_some() => Err((
                ErrorCode::PeerGone,
                self.sides[i].peer_gone.take().unwrap_or_default(),
            )),
            RequestKind::Reset => self.queue_reset(i, h),
            RequestKind::Step => self.queue_step(i, h, payload),
        }
    }

    /// The request's kind, once its header is piste's and its side is played by a learner.
    fn admit(&self, i: usize, h: &Request) -> Result<RequestKind, Refusal> {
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
                    "the {} side is played by {}, not a learner",
                    self.sides[i].label, self.args.players[i]
                ),
            ));
        }
        Ok(kind)
    }

    /// Attaches learner `id` to side `i` and answers with the engine's description; a side keeps
    /// the learner it has unless that one is found dead now.
    fn hello(&mut self, i: usize, h: &Request, id: u128) -> Result<(), Refusal> {
        let label = self.sides[i].label;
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
            .map_err(unsent)
    }

    /// Sets the opponent of side `i`'s learner (the other side, if an engine plays it) in one env
    /// or all of them.
    fn set_opponent(&mut self, i: usize, h: &Request) -> Result<(), Refusal> {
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
        // Fitted once, so every env it is given to shares the one policy object.
        let c = resolve_policy(name)
            .map(Player::Policy)
            .and_then(|c| c.fitted(self.engine.batch.model()))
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
            .map_err(unsent)
    }

    /// Queues side `i`'s reset for the lockstep; a learner that re-attached to a running batch is
    /// answered at once with the current observations instead.
    fn queue_reset(&mut self, i: usize, h: &Request) -> Result<(), Refusal> {
        let label = self.sides[i].label;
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
                .map_err(unsent)?;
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
        Ok(())
    }

    /// Checks side `i`'s actions for the next step (its number, their count, finite values) and
    /// queues them for the lockstep.
    fn queue_step(&mut self, i: usize, h: &Request, payload: &[f64]) -> Result<(), Refusal> {
        let label = self.sides[i].label;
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
        let na = self.engine.batch.action_size();
        let want = self.engine.n * na;
        if payload.len() != want {
            return Err((
                ErrorCode::Malformed,
                format!(
                    "{label} actions hold {} values; {} envs x {na} motors = {want} are needed",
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
                    k / na,
                    k % na
                ),
            ));
        }
        let a = self.sides[i].agent.index();
        for (e, row) in payload.chunks(na).enumerate() {
            self.engine.actions[e * 2 * na + a * na..e * 2 * na + (a + 1) * na]
                .copy_from_slice(row);
        }
        self.sides[i].fresh = false;
        self.sides[i].pending = Some(Pending::Step { request: h.request });
        Ok(())
    }
}
