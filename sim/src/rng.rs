//! Seeded generators. Every random draw in a match comes from a generator seeded by
//! (seed, env index, episode index, stream), so an episode's randomness depends on nothing else:
//! not on the thread that runs it, the batch size, or what earlier episodes drew.

use rand_pcg::Pcg64Mcg;

/// Independent streams within one episode.
#[derive(Debug, Clone, Copy)]
pub enum Stream {
    /// Start-state noise and on-guard noise.
    StartNoise = 1,
    /// The left fencer's built-in opponent policy.
    LeftPolicy = 2,
    /// The right fencer's built-in opponent policy.
    RightPolicy = 3,
}

/// splitmix64: spreads structured inputs (0, 1, 2, ...) over the whole seed space.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The generator of one stream of one episode.
pub fn episode_rng(seed: u64, env_index: u64, episode: u64, stream: Stream) -> Pcg64Mcg {
    let a = mix(seed ^ mix(env_index ^ mix(episode ^ mix(stream as u64))));
    let b = mix(a ^ 0x5851_f42d_4c95_7f2d);
    Pcg64Mcg::new((u128::from(a) << 64) | u128::from(b) | 1)
}

/// A generator's full state, for hashing and snapshots.
pub fn rng_state(rng: &Pcg64Mcg) -> u128 {
    // Pcg64Mcg has no public state accessor; its serde form is the state itself. Cloning and drawing
    // would advance a copy only, so derive a fingerprint from a clone's next two outputs instead.
    use rand::RngCore;
    let mut copy = rng.clone();
    (u128::from(copy.next_u64()) << 64) | u128::from(copy.next_u64())
}

/// The generator of every random stream in a match (`episode_rng`).
pub type Rng = Pcg64Mcg;

#[cfg(test)]
mod tests {
    use rand::RngCore;

    use super::*;

    #[test]
    fn streams_and_episodes_differ() {
        let a = episode_rng(1, 0, 0, Stream::StartNoise).next_u64();
        assert_ne!(a, episode_rng(1, 0, 1, Stream::StartNoise).next_u64());
        assert_ne!(a, episode_rng(1, 1, 0, Stream::StartNoise).next_u64());
        assert_ne!(a, episode_rng(1, 0, 0, Stream::LeftPolicy).next_u64());
        assert_eq!(a, episode_rng(1, 0, 0, Stream::StartNoise).next_u64());
    }
}
