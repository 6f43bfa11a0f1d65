//! Each optimizer's own random stream: seeded, serializable with its state, and
//! independent of the scenarios' streams.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::validate::{Check, Checked};

/// ChaCha8 keyed by a seed; uniforms from 53 bits, normals by Box–Muller (both of
/// each pair used). Serialized as its seed, its position in the stream and the spare
/// normal, which rebuild it exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "SavedRandom", try_from = "SavedRandom")]
pub struct Random {
    seed: u64,
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

/// Words in one ChaCha stream: 2⁶⁴ blocks of 16.
const STREAM_WORDS: u128 = 1 << 68;

/// The largest normal [`Random::normal`] draws: 1 − u ≥ 2⁻⁵³, so the Box–Muller
/// radius is at most √(2 · 53 ln 2) ≈ 8.572.
const LARGEST_NORMAL: f64 = 8.58;

/// [`Random`] as stored: the word position is a decimal string (JSON has no u128).
#[derive(Serialize, Deserialize)]
struct SavedRandom {
    seed: u64,
    word_position: String,
    spare: Option<f64>,
}

impl From<Random> for SavedRandom {
    fn from(r: Random) -> SavedRandom {
        SavedRandom {
            seed: r.seed,
            word_position: r.rng.get_word_pos().to_string(),
            spare: r.spare,
        }
    }
}

impl TryFrom<SavedRandom> for Random {
    type Error = String;

    fn try_from(saved: SavedRandom) -> Result<Random, String> {
        let position: u128 = saved
            .word_position
            .parse()
            .map_err(|_| format!("`{}` is not a stream position", saved.word_position))?;
        // ChaCha's block counter has 64 bits: a later position would silently wrap
        // to the stream's start.
        if position >= STREAM_WORDS {
            return Err(format!(
                "random: `word_position` {position} lies beyond the stream's {STREAM_WORDS} words"
            ));
        }
        let mut random = Random::new(saved.seed);
        random.rng.set_word_pos(position);
        random.spare = saved.spare;
        Ok(random)
    }
}

impl Random {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Random {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..].copy_from_slice(b"pegasus-optimizer-stream");
        Random {
            seed,
            rng: ChaCha8Rng::from_seed(key),
            spare: None,
        }
    }

    /// The seed the stream was keyed with.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Checks the stream of `owner`'s field `field`, seeded by `config.seed` = `seed`:
    /// the same seed (a stream is only ever keyed by the configuration's), and a
    /// spare normal that Box–Muller can draw (bincode could carry any bits).
    pub(crate) fn validate(&self, check: Check, field: &str, seed: u64) -> Checked {
        if self.seed != seed {
            return check.inconsistent(
                &format!("{field}.seed"),
                format!("{} differs from `config.seed` {seed}", self.seed),
            );
        }
        if let Some(z) = self.spare
            && (z.is_nan() || z.abs() > LARGEST_NORMAL)
        {
            return check.out_of_range(
                &format!("{field}.spare"),
                z,
                format!("a normal draw, at most {LARGEST_NORMAL} in size"),
            );
        }
        Ok(())
    }

    /// Sets the spare normal, as a corrupted state could.
    #[cfg(test)]
    pub(crate) fn normal_spare_for_tests(&mut self, z: f64) {
        self.spare = Some(z);
    }

    /// A uniform on `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // 1 − u lies in (0, 1], so the logarithm is finite.
        let radius = (-2.0 * (1.0 - self.uniform()).ln()).sqrt();
        let angle = std::f64::consts::TAU * self.uniform();
        self.spare = Some(radius * angle.sin());
        radius * angle.cos()
    }

    /// `n` standard normals.
    pub fn normals(&mut self, n: usize) -> Vec<f64> {
        (0..n).map(|_| self.normal()).collect()
    }

    /// ±1 with equal probability.
    pub fn sign(&mut self) -> f64 {
        if self.rng.next_u64() >> 63 == 0 {
            1.0
        } else {
            -1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_repeat_and_round_trip_through_json() {
        let mut a = Random::new(3);
        a.normal(); // leaves a spare
        let saved = serde_json::to_string(&a).unwrap();
        let mut b: Random = serde_json::from_str(&saved).unwrap();
        for _ in 0..10 {
            assert_eq!(a.normal().to_bits(), b.normal().to_bits());
        }
        assert_ne!(Random::new(3).uniform(), Random::new(4).uniform());
    }

    #[test]
    fn positions_past_the_stream_are_refused() {
        let mut saved = serde_json::to_value(Random::new(3)).unwrap();
        saved["word_position"] = serde_json::json!((STREAM_WORDS + 5).to_string());
        let error = serde_json::from_value::<Random>(saved)
            .unwrap_err()
            .to_string();
        assert!(error.contains("`word_position`"), "{error}");
    }

    #[test]
    fn normals_have_unit_variance() {
        let mut r = Random::new(9);
        let n = 100_000;
        let z = r.normals(n);
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
    }
}
