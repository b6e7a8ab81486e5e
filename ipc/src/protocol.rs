//! What travels through shared memory, declared once. Every sample carries a `#[repr(C)]` header
//! (iceoryx2's user header) and a `u64` (replies: bytes, [`SECTION_ALIGN`]-aligned) or `f64` (actions) slice payload; the Python side reads the same
//! offsets through the pyo3 module, never a restatement of them.
//!
//! Per engine and side (`left`, `right`) there are two publish-subscribe services and one event:
//!
//! | service               | publisher | subscriber | payload                                 |
//! |-----------------------|-----------|------------|-----------------------------------------|
//! | `piste/<side>/request`| learner   | engine     | [`Request`] header, `n x 10` `f64` actions |
//! | `piste/<side>/reply`  | engine    | learner    | [`Reply`] header, bytes laid out by [`ResultLayout`] (or JSON, or hashes) |
//! | `piste/<side>/wake`   | engine    | learner    | event: a reply is waiting               |
//! | `piste/engine/wake`   | learners  | engine     | event: a request is waiting             |
//!
//! Service names are the same for every engine: what keeps engines apart is the iceoryx2 file
//! prefix, derived from the engine's name (see [`crate::names`]).

use iceoryx2::prelude::ZeroCopySend;
use piste_sim::EnvInfo;

/// "PIST" in every header: a sample from a foreign publisher is refused.
pub const MAGIC: u32 = 0x5453_4950;
/// Bumped whenever a header, the payload layout or what a learner reads of the engine's description
/// changes (6: the description carries the action bounds).
pub const PROTOCOL_VERSION: u32 = 6;
/// Room for an opponent name or path (requests) and an error message (replies).
pub const TEXT_LEN: usize = 256;
/// The smallest reply payload a publisher can loan: room for the JSON description of the engine.
pub const MIN_REPLY_BYTES: usize = 64 * 1024;

/// What a learner asks for.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestKind {
    /// Attach as this side's learner; `value` carries the learner's node id (low 64 bits),
    /// `value2` the high 64 bits, `seed` its pid. Answered with [`ReplyKind::Hello`].
    Hello = 1,
    /// Reset the batch (`has_seed` / `seed`), in lockstep with the other learner if there is one.
    Reset = 2,
    /// The actions of step `step` (1-based: the first step after a reset is the engine's step
    /// counter + 1); the payload is `n x 10` f64.
    Step = 3,
    /// Every env's state hash, answered with [`ReplyKind::Hashes`].
    Hashes = 4,
    /// Who plays this learner's opponent from each env's next reset: `text` is the opponent's
    /// name or an actor file; `env` is one env or -1 for all.
    SetOpponent = 5,
    /// The learner leaves; the side waits for a new one.
    Detach = 6,
}

impl RequestKind {
    pub fn from_u32(v: u32) -> Option<RequestKind> {
        Some(match v {
            1 => RequestKind::Hello,
            2 => RequestKind::Reset,
            3 => RequestKind::Step,
            4 => RequestKind::Hashes,
            5 => RequestKind::SetOpponent,
            6 => RequestKind::Detach,
            _ => return None,
        })
    }
}

/// What the engine answers.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyKind {
    /// The payload is the engine's description as JSON ([`crate::meta::Meta`]), `len` bytes.
    Hello = 1,
    /// The payload holds the first observations of a reset (or, for a side re-attached to a running
    /// batch, the current ones), laid out by [`ResultLayout`].
    Reset = 2,
    /// The payload holds step `step`'s results, laid out by [`ResultLayout`].
    Step = 3,
    /// The payload is `n` u64 state hashes.
    Hashes = 4,
    /// A control request was carried out.
    Ack = 5,
    /// The request was refused: `text` says why, `code` says what kind of error (see [`ErrorCode`]).
    Error = 6,
    /// The engine is stopping: no more replies will come.
    Shutdown = 7,
}

impl ReplyKind {
    pub fn from_u32(v: u32) -> Option<ReplyKind> {
        Some(match v {
            1 => ReplyKind::Hello,
            2 => ReplyKind::Reset,
            3 => ReplyKind::Step,
            4 => ReplyKind::Hashes,
            5 => ReplyKind::Ack,
            6 => ReplyKind::Error,
            7 => ReplyKind::Shutdown,
            _ => return None,
        })
    }
}

/// The kind of a refused request, so the learner raises the right exception.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorCode {
    /// A malformed sample: foreign magic, wrong version, unknown kind, wrong payload size.
    Malformed = 1,
    /// A step whose sequence number is not the next step.
    Sequence = 2,
    /// An action holding NaN or infinity.
    Action = 3,
    /// A bad argument (unknown opponent, env out of range, a side played by an opponent, ...).
    Config = 4,
    /// The two learners disagree (one resets while the other steps, different seeds).
    Lockstep = 5,
    /// The other side's learner died or left while this one waited for it (or since its last
    /// request); nothing was stepped, and the same request waits for a new learner on that side.
    PeerGone = 6,
}

impl ErrorCode {
    pub fn from_u32(v: u32) -> ErrorCode {
        match v {
            2 => ErrorCode::Sequence,
            3 => ErrorCode::Action,
            4 => ErrorCode::Config,
            5 => ErrorCode::Lockstep,
            6 => ErrorCode::PeerGone,
            _ => ErrorCode::Malformed,
        }
    }
}

/// The header of a learner's request.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct Request {
    pub magic: u32,
    pub version: u32,
    /// A [`RequestKind`].
    pub kind: u32,
    /// 1 when `seed` is set (reset).
    pub has_seed: u32,
    /// The learner's own counter, echoed in the reply.
    pub request: u64,
    /// For [`RequestKind::Step`]: which step these actions are for.
    pub step: u64,
    pub seed: u64,
    /// For [`RequestKind::SetOpponent`]: an env index, or -1 for every env.
    pub env: i64,
    /// Request-specific (the learner's node id for [`RequestKind::Hello`]).
    pub value: u64,
    pub value2: u64,
    /// Bytes of `text` used.
    pub text_len: u32,
    pub _pad: u32,
    pub text: [u8; TEXT_LEN],
}

impl Default for Request {
    fn default() -> Request {
        Request::new(RequestKind::Hello, 0)
    }
}

impl Request {
    pub fn new(kind: RequestKind, request: u64) -> Request {
        Request {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            kind: kind as u32,
            has_seed: 0,
            request,
            step: 0,
            seed: 0,
            env: -1,
            value: 0,
            value2: 0,
            text_len: 0,
            _pad: 0,
            text: [0; TEXT_LEN],
        }
    }

    /// Stores `s` in `text`, cut at `TEXT_LEN` bytes (on a character boundary).
    pub fn set_text(&mut self, s: &str) {
        let n = fit(s, TEXT_LEN);
        self.text[..n].copy_from_slice(&s.as_bytes()[..n]);
        self.text_len = n as u32;
    }

    /// The text, if it is valid UTF-8 within bounds.
    pub fn text(&self) -> Option<&str> {
        let n = self.text_len as usize;
        if n > TEXT_LEN {
            return None;
        }
        std::str::from_utf8(&self.text[..n]).ok()
    }
}

/// The header of an engine's reply.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct Reply {
    pub magic: u32,
    pub version: u32,
    /// A [`ReplyKind`].
    pub kind: u32,
    /// An [`ErrorCode`] for [`ReplyKind::Error`], else 0.
    pub code: u32,
    /// The `request` counter of the request this answers (0 for a shutdown).
    pub request: u64,
    /// The engine's step counter after this reply: steps taken since the engine started.
    pub step: u64,
    /// Bytes of the payload used.
    pub len: u64,
    pub text_len: u32,
    /// Nanoseconds the engine spent in the batch's step for this reply (0 for other replies):
    /// lets a benchmark take the transport's share of a round trip.
    pub engine_ns: u32,
    pub text: [u8; TEXT_LEN],
}

impl Default for Reply {
    fn default() -> Reply {
        Reply::new(ReplyKind::Ack, 0, 0)
    }
}

impl Reply {
    pub fn new(kind: ReplyKind, request: u64, step: u64) -> Reply {
        Reply {
            magic: MAGIC,
            version: PROTOCOL_VERSION,
            kind: kind as u32,
            code: 0,
            request,
            step,
            len: 0,
            text_len: 0,
            engine_ns: 0,
            text: [0; TEXT_LEN],
        }
    }

    pub fn set_text(&mut self, s: &str) {
        let n = fit(s, TEXT_LEN);
        self.text[..n].copy_from_slice(&s.as_bytes()[..n]);
        self.text_len = n as u32;
    }

    pub fn text(&self) -> String {
        let n = (self.text_len as usize).min(TEXT_LEN);
        String::from_utf8_lossy(&self.text[..n]).into_owned()
    }
}

fn fit(s: &str, cap: usize) -> usize {
    let mut n = s.len().min(cap);
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    n
}

/// Byte offsets of one side's results inside a reply payload, for `n` envs, `terms` reward terms
/// and the served sport's observation and action sizes (the learner checks them against the meta).
/// Every section starts on an 8-byte boundary, and so does the payload (a slice of u64).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ResultLayout {
    pub n_envs: usize,
    pub n_terms: usize,
    /// f32 values in one observation: the served sport's (fencing: 60).
    pub obs_size: usize,
    /// f64 values in one env's action: the served sport's (fencing: 10).
    pub action_size: usize,
    /// n x [`EnvInfo`] (the verdict, shared by both sides).
    pub info: usize,
    /// n x obs_size f32: this side's observations (after an automatic reset, the new episode's first).
    pub obs: usize,
    /// n x obs_size f32: the last observation of an episode that ended this step (other rows unspecified).
    pub final_obs: usize,
    /// n f32: this side's rewards.
    pub rewards: usize,
    /// n x terms f32: this side's weighted shaped terms.
    pub terms: usize,
    /// n u8.
    pub terminated: usize,
    /// n u8.
    pub truncated: usize,
    /// Total bytes.
    pub size: usize,
}

/// Where each section of a reply starts, and the reply payload's alignment: a cache line. The
/// numpy views a learner gets are the sample itself, and torch's CPU matmul kernels round
/// differently for an input that is not 16-byte aligned, so 8-aligned observations gave a policy
/// other bits than the in-process engine's (malloc'd, 16-aligned) ones.
pub const SECTION_ALIGN: usize = 64;

impl ResultLayout {
    pub fn new(n_envs: usize, n_terms: usize, obs_size: usize, action_size: usize) -> ResultLayout {
        let up = |x: usize| x.div_ceil(SECTION_ALIGN) * SECTION_ALIGN;
        let n = n_envs;
        let info = 0;
        let obs = up(info + n * size_of::<EnvInfo>());
        let final_obs = up(obs + n * obs_size * 4);
        let rewards = up(final_obs + n * obs_size * 4);
        let terms = up(rewards + n * 4);
        let terminated = up(terms + n * n_terms * 4);
        let truncated = up(terminated + n);
        let size = up(truncated + n);
        ResultLayout {
            n_envs,
            n_terms,
            obs_size,
            action_size,
            info,
            obs,
            final_obs,
            rewards,
            terms,
            terminated,
            truncated,
            size,
        }
    }

    /// Number of f64 values in a step request's payload.
    pub fn action_len(&self) -> usize {
        self.n_envs * self.action_size
    }

    /// (name, offset) of every section, for the Python mirror.
    pub fn sections(&self) -> [(&'static str, usize); 7] {
        [
            ("info", self.info),
            ("obs", self.obs),
            ("final_obs", self.final_obs),
            ("rewards", self.rewards),
            ("terms", self.terms),
            ("terminated", self.terminated),
            ("truncated", self.truncated),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_do_not_overlap_and_are_aligned() {
        for (n, t, o) in [(1, 0, 60), (1, 4, 60), (3, 5, 60), (64, 4, 60), (3, 2, 37)] {
            let l = ResultLayout::new(n, t, o, 8);
            assert_eq!(l.action_len(), n * 8);
            let s = l.sections();
            let lens = [
                n * size_of::<EnvInfo>(),
                n * o * 4,
                n * o * 4,
                n * 4,
                n * t * 4,
                n,
                n,
            ];
            for (i, ((_, off), len)) in s.iter().zip(lens).enumerate() {
                assert_eq!(off % SECTION_ALIGN, 0, "{n} {t} section {i}");
                let end = off + len;
                let next = s.get(i + 1).map_or(l.size, |x| x.1);
                assert!(end <= next, "{n} {t} section {i}");
            }
        }
    }

    #[test]
    fn text_is_cut_on_a_character_boundary() {
        let mut r = Request::new(RequestKind::SetOpponent, 1);
        let long = "é".repeat(200);
        r.set_text(&long);
        assert!(r.text().is_some());
        assert!(r.text_len as usize <= TEXT_LEN);
        r.text_len = 9999;
        assert!(r.text().is_none());
    }
}
