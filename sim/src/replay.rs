//! Replays: a versioned binary file holding what a match needs to be re-simulated to the bit: the
//! rule file's and model's hashes, the parameters, the seed, env and episode index (and the rules
//! seed, where one was set), the start-noise setting, both fencers' controls per step and a state
//! hash every N steps.
//!
//! Layout (little-endian): magic `PISTERPL`, format version (u32), header length (u32) and header
//! (JSON), step count (u32), 2 x the action size f64 controls per step (the header's
//! `action_size`, absent for fencing's 10: 20 per step), hash count (u32), (step u32, hash u64) pairs,
//! the final state hash (u64), and an FNV-1a checksum (u64) of every byte before it. Every length is
//! capped before anything is allocated, so a hostile file cannot make the reader allocate gigabytes.

use std::hash::Hasher;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contest::Match;
use crate::error::{ReplayFormatError, SimError};
use crate::hash::StateHasher;
use crate::layout::FENCER_NJ;

pub const MAGIC: &[u8; 8] = b"PISTERPL";
pub const FORMAT_VERSION: u32 = 1;
const MAX_HEADER: usize = 1 << 20;
/// More steps than any rule file's episode could take (a 10-hour bout at 20 steps per second).
pub const MAX_STEPS: usize = 720_000;
/// More motors per player than any model piste reads.
pub const MAX_ACTION_SIZE: usize = 64;

/// What a replay depends on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayHeader {
    pub piste_version: String,
    pub mujoco_version: String,
    /// The rule file as recorded (used by `replay verify` unless another is given).
    pub rules_path: String,
    /// sha256 of the rule file and its includes, hex.
    pub rules_hash: String,
    /// sha256 of the generated model text, hex.
    pub model_hash: String,
    pub sport: String,
    /// Every parameter's value, in the rule file's order.
    pub params: Vec<(String, f64)>,
    pub seed: u64,
    pub env_index: u64,
    pub episode: u64,
    pub random_init: f64,
    /// A state hash is stored every this many steps.
    pub hash_every: u32,
    /// The seed of the rule file's draws where it is not `seed` (`MatchSpec::rules_seed`); absent
    /// from the file otherwise, so a replay without one reads and writes as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rules_seed: Option<u64>,
    /// Controls per player per step: the model's action size. Absent from the file for fencing's
    /// 10, so a fencing replay reads and writes as before.
    #[serde(
        default = "fencer_action_size",
        skip_serializing_if = "is_fencer_action_size"
    )]
    pub action_size: usize,
}

fn fencer_action_size() -> usize {
    FENCER_NJ
}

fn is_fencer_action_size(n: &usize) -> bool {
    *n == FENCER_NJ
}

/// A recorded match.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    pub header: ReplayHeader,
    /// Both players' controls, step after step: per step left's `header.action_size`, then right's
    /// (see [`Replay::row`]).
    pub controls: Vec<f64>,
    /// (step, state hash) every `hash_every` steps.
    pub hashes: Vec<(u32, u64)>,
    /// The state hash after the last step.
    pub final_hash: u64,
}

/// Bytes as lowercase hexadecimal: a rules or model hash as replays and `info` carry it.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Records a match as it is played.
#[derive(Debug, Clone)]
pub struct Recorder {
    replay: Replay,
}

impl Recorder {
    /// Starts recording a match that has just been reset.
    pub fn start(m: &Match, rules_path: &str, hash_every: u32) -> Recorder {
        let spec = m.spec();
        let header = ReplayHeader {
            piste_version: env!("CARGO_PKG_VERSION").to_string(),
            mujoco_version: crate::MUJOCO_VERSION.to_string(),
            rules_path: rules_path.to_string(),
            rules_hash: hex(&spec.rules().source_hash()),
            model_hash: hex(&spec.model().hash),
            sport: spec.model().sport.clone(),
            params: spec
                .params()
                .iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            seed: m.seed(),
            env_index: m.env_index(),
            episode: m.episode(),
            random_init: spec.random_init(),
            hash_every: hash_every.max(1),
            rules_seed: spec.rules_seed(),
            action_size: spec.model().action_size(),
        };
        Recorder {
            replay: Replay {
                header,
                controls: Vec::new(),
                hashes: Vec::new(),
                final_hash: m.state_hash(),
            },
        }
    }

    /// Records the step the match has just taken.
    pub fn record(&mut self, m: &Match) {
        let c = m.controls();
        self.replay.controls.extend_from_slice(&c[0]);
        self.replay.controls.extend_from_slice(&c[1]);
        let step = m.step_count();
        let hash = m.state_hash();
        if step.is_multiple_of(self.replay.header.hash_every) {
            self.replay.hashes.push((step, hash));
        }
        self.replay.final_hash = hash;
    }

    pub fn finish(self) -> Replay {
        self.replay
    }
}

impl Replay {
    /// Steps recorded.
    pub fn steps(&self) -> usize {
        self.controls.len() / (2 * self.header.action_size).max(1)
    }

    /// Step `t`'s controls (0-based): left's `header.action_size`, then right's.
    pub fn row(&self, t: usize) -> &[f64] {
        let w = 2 * self.header.action_size;
        &self.controls[t * w..(t + 1) * w]
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let header = serde_json::to_vec(&self.header).expect("a replay header always serializes");
        let mut out = Vec::with_capacity(32 + header.len() + self.controls.len() * 8);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&(self.steps() as u32).to_le_bytes());
        for v in &self.controls {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&(self.hashes.len() as u32).to_le_bytes());
        for (step, hash) in &self.hashes {
            out.extend_from_slice(&step.to_le_bytes());
            out.extend_from_slice(&hash.to_le_bytes());
        }
        out.extend_from_slice(&self.final_hash.to_le_bytes());
        let sum = checksum(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Parses a replay; every problem is an error naming what is wrong.
    pub fn from_bytes(bytes: &[u8]) -> Result<Replay, ReplayFormatError> {
        let mut r = Reader { bytes, at: 0 };
        // The magic is checked on the raw bytes: `take` keeps the checksum's 8 bytes out of reach,
        // which would call a short file that does start with the magic "not a replay".
        if !bytes.starts_with(MAGIC) {
            return Err(ReplayFormatError::NotAReplay);
        }
        if bytes.len() < MAGIC.len() + 4 + 4 + 8 {
            return Err(ReplayFormatError::TooShort { len: bytes.len() });
        }
        r.take(MAGIC.len()).map_err(|_| truncated("magic"))?;
        let version = r.u32("format version")?;
        if version != FORMAT_VERSION {
            return Err(ReplayFormatError::Version {
                version,
                reads: FORMAT_VERSION,
            });
        }
        if bytes.len() < 8 {
            return Err(ReplayFormatError::NoChecksum);
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
        let header_len = r.len("header", MAX_HEADER, 1)?;
        let header: ReplayHeader =
            serde_json::from_slice(r.take(header_len).map_err(|_| truncated("header"))?)
                .map_err(ReplayFormatError::Header)?;
        let width = header.action_size;
        if !(1..=MAX_ACTION_SIZE).contains(&width) {
            return Err(ReplayFormatError::ActionSize {
                n: width,
                cap: MAX_ACTION_SIZE,
            });
        }
        let steps = r.len("step count", MAX_STEPS, 2 * width * 8)?;
        let mut controls = Vec::with_capacity(steps * 2 * width);
        for _ in 0..steps * 2 * width {
            controls.push(f64::from_le_bytes(
                r.take(8)
                    .map_err(|_| truncated("controls"))?
                    .try_into()
                    .expect("8 bytes"),
            ));
        }
        let n_hashes = r.len("hash count", MAX_STEPS, 12)?;
        let mut hashes = Vec::with_capacity(n_hashes);
        for _ in 0..n_hashes {
            let step = r.u32("hash step")?;
            let hash = r.u64("hash")?;
            hashes.push((step, hash));
        }
        let final_hash = r.u64("final hash")?;
        if r.at != body.len() {
            return Err(ReplayFormatError::TrailingBytes {
                count: body.len().saturating_sub(r.at),
            });
        }
        if checksum(body) != stored {
            return Err(ReplayFormatError::Checksum);
        }
        Ok(Replay {
            header,
            controls,
            hashes,
            final_hash,
        })
    }

    /// Writes atomically: a temporary file in the same folder, flushed, then renamed.
    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        write_atomic(path, &self.to_bytes())
    }

    pub fn load(path: &Path) -> Result<Replay, SimError> {
        let io = |source| SimError::Io {
            path: path.display().to_string(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        let cap = (MAX_HEADER + MAX_STEPS * (2 * MAX_ACTION_SIZE * 8 + 12) + 64) as u64;
        if meta.len() > cap {
            return Err(SimError::Replay {
                path: path.display().to_string(),
                source: ReplayFormatError::TooLarge { len: meta.len() },
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        Replay::from_bytes(&bytes).map_err(|source| SimError::Replay {
            path: path.display().to_string(),
            source,
        })
    }
}

fn truncated(what: &'static str) -> ReplayFormatError {
    ReplayFormatError::Truncated { what }
}

fn checksum(bytes: &[u8]) -> u64 {
    let mut h = StateHasher::default();
    h.write(bytes);
    h.finish()
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], ()> {
        // The last 8 bytes are the checksum, never part of the body.
        let end = self.at.checked_add(n).ok_or(())?;
        if end > self.bytes.len().saturating_sub(8) {
            return Err(());
        }
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, ReplayFormatError> {
        Ok(u32::from_le_bytes(
            self.take(4)
                .map_err(|_| truncated(what))?
                .try_into()
                .expect("4 bytes"),
        ))
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, ReplayFormatError> {
        Ok(u64::from_le_bytes(
            self.take(8)
                .map_err(|_| truncated(what))?
                .try_into()
                .expect("8 bytes"),
        ))
    }
    /// A count, capped, and checked against the bytes left so nothing is allocated for a lie.
    fn len(
        &mut self,
        what: &'static str,
        cap: usize,
        item_size: usize,
    ) -> Result<usize, ReplayFormatError> {
        let n = self.u32(what)? as usize;
        if n > cap {
            return Err(ReplayFormatError::OverLimit { what, n, cap });
        }
        if n.saturating_mul(item_size) > self.bytes.len().saturating_sub(8 + self.at) {
            return Err(truncated(what));
        }
        Ok(n)
    }
}

/// Writes a file atomically: a temporary file in the same folder, flushed to disk, then renamed over
/// the target, so a reader never sees half a file and an interrupted write loses nothing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let io = |source| SimError::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| SimError::NotAFilePath {
        path: path.to_path_buf(),
    })?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// What re-simulating a replay found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verification {
    Identical {
        steps: usize,
    },
    /// The first stored hash that differs, at this step.
    Differs {
        step: u32,
        expected: u64,
        got: u64,
    },
}

/// Re-simulates a replay in `m` (built from the replay's rules and parameters; it takes the replay's
/// rules seed) and compares hashes.
pub fn verify(replay: &Replay, m: &mut Match) -> Result<Verification, SimError> {
    play(replay, m, |_| {})
}

/// Re-simulates a replay like [`verify`], handing `frame` the match after the reset and after every
/// step (so `frame` is called once more than there are steps). It stops at the first stored hash
/// that differs: `frame` has then seen the steps up to that one.
pub fn play(
    replay: &Replay,
    m: &mut Match,
    mut frame: impl FnMut(&Match),
) -> Result<Verification, SimError> {
    let h = &replay.header;
    m.set_rules_seed(h.rules_seed);
    m.reset_episode(h.seed, h.env_index, h.episode);
    frame(m);
    let mut next = replay.hashes.iter().peekable();
    for t in 0..replay.steps() {
        if m.outcome().terminated() {
            return Err(SimError::ReplayPastEnd { step: t });
        }
        let (left, right) = replay.row(t).split_at(replay.header.action_size);
        m.step(left, right)?;
        frame(m);
        let step = m.step_count();
        while let Some((s, expected)) = next.peek() {
            if *s > step {
                break;
            }
            let got = m.state_hash();
            if *s == step && got != *expected {
                return Ok(Verification::Differs {
                    step,
                    expected: *expected,
                    got,
                });
            }
            next.next();
        }
    }
    let got = m.state_hash();
    if got != replay.final_hash {
        return Ok(Verification::Differs {
            step: m.step_count(),
            expected: replay.final_hash,
            got,
        });
    }
    Ok(Verification::Identical {
        steps: replay.steps(),
    })
}

/// The earlier version of a shipped sport a replay was recorded with, if piste still ships it: a
/// sport's folder keeps each earlier version of its files under `history/<version>/`, and the one
/// whose hash is `hash` (the replay's `rules_hash`) is the one. `path` is the rule file the replay
/// names (or a file of the same name in the sport's folder); `None` when no version matches, so the
/// caller's own hash check reports the mismatch.
pub fn earlier_version(path: &Path, hash: &str) -> Option<piste_rules::RuleSet> {
    earlier_versions(path)
        .into_iter()
        .find_map(|p| compiled_with_hash(&p, hash))
}

/// The file of [`earlier_version`]: the one lookup replays and resumed runs share.
pub fn earlier_version_file(path: &Path, hash: &str) -> Option<PathBuf> {
    earlier_versions(path)
        .into_iter()
        .find(|p| compiled_with_hash(p, hash).is_some())
}

/// Every `history/<version>/NAME` beside `path`, in version order.
fn earlier_versions(path: &Path) -> Vec<PathBuf> {
    let (Some(name), Some(parent)) = (path.file_name(), path.parent()) else {
        return Vec::new();
    };
    let Ok(entries) = std::fs::read_dir(parent.join("history")) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path().join(name)))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
}

fn compiled_with_hash(path: &Path, hash: &str) -> Option<piste_rules::RuleSet> {
    piste_rules::RuleSet::from_file(path)
        .ok()
        .filter(|r| hex(&r.source_hash()) == hash)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_file_that_starts_with_the_magic_is_called_truncated() {
        for n in 8..40 {
            let mut b = MAGIC.to_vec();
            b.extend(std::iter::repeat_n(1u8, n - 8));
            let e = Replay::from_bytes(&b).unwrap_err().to_string();
            assert!(!e.contains("does not start with"), "{n} bytes: {e}");
        }
        assert!(
            Replay::from_bytes(b"PISTERP")
                .unwrap_err()
                .to_string()
                .contains("does not start with")
        );
        assert!(
            Replay::from_bytes(b"PISTERPL\x01\x00\x00\x00")
                .unwrap_err()
                .to_string()
                .starts_with("truncated: 12 bytes")
        );
    }
}
