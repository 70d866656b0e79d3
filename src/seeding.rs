//! Deriving independent, reproducible seeds from one user seed.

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
