//! Deriving independent, reproducible seeds from one user seed, and a
//! generator's exact position for resume snapshots.

use anyhow::{bail, Context, Result};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// SplitMix64 finaliser: a well-mixed 64-bit function of its input.
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of stream `stream` (e.g. "eval env, episode k") under `seed`.
pub fn derive(seed: u64, stream: &str, index: u64) -> u64 {
    let mut h = mix(seed);
    for b in stream.bytes() {
        h = mix(h ^ u64::from(b));
    }
    mix(h ^ index)
}

/// A ChaCha8 generator's exact position: seed, stream and word offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RngState {
    /// The 32-byte seed, hex.
    pub seed: String,
    pub stream: u64,
    /// Offset in 32-bit words from the start of the stream (a u128, in decimal).
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        let seed = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        RngState { seed, stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng> {
        use rand::SeedableRng;
        if self.seed.len() != 64 || !self.seed.is_ascii() {
            bail!("resume state: RNG seed '{}' is not 64 hex digits", self.seed);
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed[2 * i..2 * i + 2], 16).context("resume state: RNG seed is not hex")?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos.parse::<u128>().context("resume state: bad RNG word position")?);
        Ok(rng)
    }
}

/// A generator is resumable by itself: its position goes into the metadata.
impl crate::snapshot::Resumable for ChaCha8Rng {
    fn save_state(&self, st: &mut crate::snapshot::State, key: &str) -> Result<()> {
        st.put_meta(key, &RngState::of(self))
    }

    fn load_state(&mut self, st: &crate::snapshot::State, key: &str) -> Result<()> {
        *self = st.meta::<RngState>(key)?.restore()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn streams_differ_and_repeat() {
        use super::derive;
        assert_eq!(derive(1, "eval", 3), derive(1, "eval", 3));
        assert_ne!(derive(1, "eval", 3), derive(1, "eval", 4));
        assert_ne!(derive(1, "eval", 3), derive(1, "train", 3));
        assert_ne!(derive(1, "eval", 3), derive(2, "eval", 3));
    }
}
