//! Seeds: every random choice in handme comes from an explicit seed, split into independent
//! child seeds with [`derive_seed`] (one named stream constant per use, an index per item),
//! then fed to ChaCha8. `sim` re-exports it as `sim::derive_seed`. (`model` still mixes its
//! own with `sub_seed` in `model/data.rs`, whose values differ: moving it onto this one
//! changes the model's training data, so it is left to the model's owners.)

/// SplitMix64 of `seed` mixed with a stream tag and an index: decorrelated child seeds.
pub fn derive_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed
        ^ stream.wrapping_mul(0xd1b5_4a32_d192_ed03)
        ^ index.wrapping_mul(0x8cb9_2ba7_2f3d_8dd7);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
