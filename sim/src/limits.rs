//! Bounds on the sizes a user picks: every count has a ceiling far above real use, threads are clamped
//! to the envs they can share, and a batch's memory is estimated before anything is allocated, so one
//! wrong number is refused with the figure instead of exhausting the machine.

use crate::error::SimError;

/// Envs in one batch: far above what one machine steps usefully, far below what exhausts it.
pub const MAX_ENVS: usize = 65_536;
/// Engine threads: more than any machine's cores; more than the envs only idle.
pub const MAX_THREADS: usize = 1_024;
/// The widest start noise, U(-r, r) on every joint position and velocity: far past any pose a match
/// starts from (joint ranges are a few units), and far below the range where the noise's width is no
/// finite number (1e308).
pub const MAX_RANDOM_INIT: f64 = 100.0;
/// Episodes one `simulate` plays.
pub const MAX_EPISODES: u64 = 1_000_000_000;
/// Memory per env, measured on the foil batch (MuJoCo's data and arena, the match, the batch's
/// buffers: about 0.39 MB) and rounded up so sports with larger models stay under the estimate.
pub const ENV_BYTES: u64 = 512 << 10;
/// What the process needs besides the envs (the model, the rules, the thread stacks).
pub const BASE_BYTES: u64 = 64 << 20;

/// The threads a batch of `n_envs` runs on: `threads` checked and clamped to `n_envs`; the batch's
/// estimated memory checked against what the process may still use.
pub fn check_batch(n_envs: usize, threads: usize) -> Result<usize, SimError> {
    if n_envs > MAX_ENVS {
        return Err(SimError::TooManyEnvs {
            got: n_envs,
            limit: MAX_ENVS,
        });
    }
    if threads > MAX_THREADS {
        return Err(SimError::TooManyThreads {
            got: threads,
            limit: MAX_THREADS,
        });
    }
    check_memory(n_envs)?;
    Ok(threads.min(n_envs.max(1)))
}

/// The estimated bytes of a batch of `n_envs`.
pub fn batch_bytes(n_envs: usize) -> u64 {
    BASE_BYTES + ENV_BYTES * n_envs as u64
}

/// Refuses a batch whose estimate exceeds the memory available (or the process's address-space limit).
pub fn check_memory(n_envs: usize) -> Result<(), SimError> {
    let need = batch_bytes(n_envs);
    if let Some((have, what)) = available_bytes()
        && need > have
    {
        return Err(SimError::Memory {
            n_envs,
            need,
            per_env: ENV_BYTES,
            have,
            what,
        });
    }
    Ok(())
}

pub(crate) fn mb(b: u64) -> String {
    if b >= 10 << 30 {
        format!("{:.0} GB", b as f64 / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MB", b as f64 / (1u64 << 20) as f64).replace(".0 MB", " MB")
    }
}

/// The smaller of the memory the system has available and the process's address-space limit, with
/// which it is; None where neither can be read (then nothing is refused on memory).
pub fn available_bytes() -> Option<(u64, &'static str)> {
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| kb_field(&t, "MemAvailable:"))
        .map(|b| (b, "the memory available"));
    let limits = std::fs::read_to_string("/proc/self/limits").ok();
    let limits = limits.as_deref().unwrap_or("");
    let address =
        limit_line(limits, "Max address space").map(|b| (b, "the address-space limit (ulimit -v)"));
    let data = limit_line(limits, "Max data size").map(|b| (b, "the data-size limit (ulimit -d)"));
    [mem, address, data]
        .into_iter()
        .flatten()
        .min_by_key(|(b, _)| *b)
}

fn kb_field(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .split_whitespace()
        .next()?
        .parse::<u64>()
        .ok()
        .map(|kb| kb * 1024)
}

fn limit_line(text: &str, key: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(key))?;
    // "Max address space  <soft> <hard> bytes"; "unlimited" parses to None.
    line[key.len()..]
        .split_whitespace()
        .next()?
        .parse::<u64>()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_above_their_bound_are_refused_with_the_bound() {
        let e = check_batch(MAX_ENVS + 1, 1).unwrap_err().to_string();
        assert!(e.contains("65536") && e.contains("n_envs = 65537"), "{e}");
        let e = check_batch(1, 100_000).unwrap_err().to_string();
        assert!(e.contains("threads = 100000") && e.contains("1024"), "{e}");
    }

    #[test]
    fn threads_are_clamped_to_the_envs() {
        assert_eq!(check_batch(4, 64).unwrap(), 4);
        assert_eq!(check_batch(64, 8).unwrap(), 8);
    }

    #[test]
    fn limits_are_parsed_from_proc() {
        let limits = "Limit                     Soft Limit           Hard Limit           Units\nMax address space         2147483648           unlimited            bytes\n";
        assert_eq!(limit_line(limits, "Max address space"), Some(2 << 30));
        assert_eq!(
            limit_line(
                "Max address space         unlimited            unlimited            bytes",
                "Max address space"
            ),
            None
        );
        assert_eq!(
            limit_line(
                "Max data size             1048576              unlimited            bytes",
                "Max data size"
            ),
            Some(1 << 20)
        );
        assert_eq!(
            kb_field(
                "MemTotal: 10 kB\nMemAvailable:   2048 kB\n",
                "MemAvailable:"
            ),
            Some(2 << 20)
        );
    }

    #[test]
    fn the_estimate_names_its_figure() {
        assert_eq!(mb(ENV_BYTES), "0.5 MB");
        assert_eq!(batch_bytes(2) - batch_bytes(1), ENV_BYTES);
    }
}
