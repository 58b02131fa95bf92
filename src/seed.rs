//! Seeds: every random choice in handme comes from an explicit seed, split into independent
//! child seeds with [`derive_seed`] (one named stream constant per use, an index per item),
//! then fed to ChaCha8. `sim` re-exports it as `sim::derive_seed`.
//!
//! Every other seed mixing in the crate lives here too, each kept with the values it has
//! always given (records, bundled models and their training data depend on them): the
//! model's [`sub_seed`], grasp-bench's [`grasp_trial_seed`] and the grasp executor's
//! [`xor_seed`]. New uses take [`derive_seed`].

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

/// The model's own mixer (SplitMix64's finaliser of `seed ^ stream * golden`): the seeds of
/// its splits, training pairs, crops and evaluation runs. Its values differ from
/// [`derive_seed`]'s; moving the model onto that one changes its training data.
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// grasp-bench's seed of trial `trial` of a run seeded `seed`: `seed * 1000 + trial`
/// (wrapping), the same for every class.
pub fn grasp_trial_seed(seed: u64, trial: u64) -> u64 {
    seed.wrapping_mul(1000).wrapping_add(trial)
}

/// `seed` with `index` xor-ed in `shift` bits up: the grasp executor's per-candidate IK
/// (`shift` 8) and planner (`shift` 0) seeds, and a synthetic crop source's per-class seed.
/// A weak mix (nearby seeds share streams), kept for the values it gives.
pub fn xor_seed(seed: u64, index: u64, shift: u32) -> u64 {
    seed ^ (index << shift)
}
