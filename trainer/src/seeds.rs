//! Every seed a training run derives from its `--seed`, defined once: a fixed mix of the
//! run seed and a counter, fed to `rand`'s [`SeedableRng`] (the one seeded RNG family of
//! the std crates) or to a component's reseed. The mixes are part of what makes a run
//! reproducible and resumable: changing one changes every trained result.

use rand::SeedableRng;
use rand::rngs::StdRng;

/// The generator of PPO iteration `iteration` (minibatch shuffling, action noise):
/// `seed · 0x9E37_79B9_7F4A_7C15 ⊕ iteration`.
pub fn iteration_rng(seed: u64, iteration: u64) -> StdRng {
    StdRng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ iteration)
}

/// The seed of the high level for the checkpoint interval starting after `iteration`:
/// `seed · 0xD6E8_FEB8_6659_FD93 ⊕ (iteration + 1)`.
pub fn interval_seed(seed: u64, iteration: u64) -> u64 {
    seed.wrapping_mul(0xD6E8_FEB8_6659_FD93) ^ iteration.wrapping_add(1)
}

/// The seed of episode `episode` of environment `env` after a reset with `seed` (the
/// users' placement and motion, the localization error, the initial focal points): a
/// SplitMix64-style finalizer of `seed ⊕ env·φ ⊕ episode·c`.
pub fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    let mut x = seed ^ (env as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^= episode.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 31)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 29)
}

#[cfg(test)]
mod tests {
    use rand::Rng as _;

    use super::*;

    /// The mixes are pinned: a changed constant would silently change every run.
    #[test]
    fn the_mixes_are_the_pinned_ones() {
        assert_eq!(interval_seed(0, 0), 1);
        assert_eq!(interval_seed(1, 4), 0xD6E8_FEB8_6659_FD93 ^ 5);
        let want = StdRng::seed_from_u64(3u64.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 7).next_u64();
        assert_eq!(iteration_rng(3, 7).next_u64(), want);
        assert_eq!(episode_seed(0, 0, 0), 0);
        let x = 5u64
            ^ 2u64.wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ 3u64.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        let x = (x ^ (x >> 31)).wrapping_mul(0x94D0_49BB_1331_11EB);
        assert_eq!(episode_seed(5, 2, 3), x ^ (x >> 29));
    }
}
