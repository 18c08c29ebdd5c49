//! Seeds and random draws shared by every seeded stage.
//!
//! A run has one seed; each independent piece of random work (a block, a cluster, a tile, a
//! scan window) gets its own stream, seeded by mixing the run seed with stable ids, so results
//! do not depend on the thread schedule. The mixing is splitmix64 (Steele, Lea & Flood 2014),
//! written out so it is the same on every platform and Rust version (std's hashers are not).
//!
//! The seed derivations ([`stable_seed`], [`mix_seed`], [`mix_seed_ids`]) and the two normal
//! draws ([`standard_normal`], [`standard_normal_floored`]) differ in detail because each fixes
//! the seeded outputs of its users: changing one changes those outputs. New code should use
//! [`stable_seed`] and [`standard_normal`].

use rand::Rng;

/// The golden-ratio increment of splitmix64 (2⁶⁴ / φ).
const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// The splitmix64 finaliser (a bijective 64-bit mix): every output bit depends on every input
/// bit.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One splitmix64 step on state `z`: adds the golden-ratio increment, then [`mix64`].
#[inline]
pub fn splitmix64(z: u64) -> u64 {
    mix64(z.wrapping_add(GOLDEN_GAMMA))
}

/// A seed for one random task from the run seed, a key (e.g. a block id or a stage name) and a
/// number (e.g. a cluster index): FNV-1a over the key's bytes, mixed with splitmix64.
pub fn stable_seed(run_seed: u64, key: &str, id: u64) -> u64 {
    let mut h = FNV_OFFSET;
    for b in key.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(FNV_PRIME);
    }
    splitmix64(splitmix64(run_seed ^ h) ^ id)
}

/// Mixes a run seed with one stable id (the 2D LiDAR pipeline's windows, runs and sides).
#[inline]
pub fn mix_seed(seed: u64, id: u64) -> u64 {
    mix64(seed ^ id.wrapping_mul(GOLDEN_GAMMA))
}

/// Mixes a run seed with a list of stable ids, one after the other (the synthetic orchard's
/// tiles and layers).
pub fn mix_seed_ids(seed: u64, ids: &[u64]) -> u64 {
    let mut h = seed ^ GOLDEN_GAMMA;
    for &id in ids {
        h = splitmix64(h ^ splitmix64(id.wrapping_add(0xD1B5_4A32_D192_ED03)));
    }
    h
}

/// A standard normal draw by Box–Muller from two uniforms: `u1` in (0, 1], `u2` in [0, 1).
#[inline]
pub fn box_muller(u1: f64, u2: f64) -> f64 {
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A standard normal draw (Box–Muller; two uniforms from `rng`, the first in [ε, 1)).
#[inline]
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = rng.gen_range(f64::EPSILON..1.0);
    let u2: f64 = rng.gen();
    box_muller(u1, u2)
}

/// A standard normal draw (Box–Muller; two uniforms from `rng`, the first from `gen()` floored
/// at 1e-300). The synthetic orchard's draw: it consumes its uniforms differently from
/// [`standard_normal`], and its seeded scenes depend on it.
#[inline]
pub fn standard_normal_floored<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u1: f64 = rng.gen::<f64>().max(1e-300);
    let u2: f64 = rng.gen();
    box_muller(u1, u2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn seeds_are_fixed_and_mix() {
        // Fixed values: a change here changes every run's results; do it knowingly.
        // (values from an independent FNV-1a + splitmix64 implementation)
        assert_eq!(stable_seed(42, "R01B01", 0), 0x6e7a_8c06_7a58_d08d);
        assert_eq!(stable_seed(7, "", 3), 0xc494_8119_d364_8b16);
        assert_ne!(stable_seed(42, "R01B01", 0), stable_seed(42, "R01B02", 0));
        assert_ne!(stable_seed(42, "R01B01", 0), stable_seed(42, "R01B01", 1));
        assert_ne!(stable_seed(42, "R01B01", 0), stable_seed(43, "R01B01", 0));
        assert_eq!(splitmix64(0), 0xe220_a839_7b1d_cdaf);
        assert_ne!(mix_seed(1, 2), mix_seed(1, 3));
        assert_ne!(mix_seed_ids(1, &[2, 0]), mix_seed_ids(1, &[2, 1]));
        assert_ne!(mix_seed_ids(1, &[2]), mix_seed_ids(1, &[2, 0]));
    }

    #[test]
    fn normal_draws_have_unit_spread() {
        for draw in [
            standard_normal::<ChaCha8Rng>,
            standard_normal_floored::<ChaCha8Rng>,
        ] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let n = 20_000;
            let v: Vec<f64> = (0..n).map(|_| draw(&mut rng)).collect();
            let mean = v.iter().sum::<f64>() / n as f64;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
            assert!(
                mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
                "{mean} {var}"
            );
        }
    }
}
