//! Seeded, cheap noise for the simulator: a ChaCha8 stream and an approximate Gaussian.
//!
//! The Gaussian is the Irwin-Hall sum of four 16-bit uniforms taken from one 64-bit draw,
//! scaled to unit variance: one generator call per sample, tails bounded at about 3.46 sigma
//! (fine for sensor noise and random processes; documented in the README).

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A deterministic noise source.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: ChaCha8Rng,
}

impl Noise {
    /// A stream from a seed and a stream id (independent streams for independent processes).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Approximately standard normal (zero mean, unit variance).
    pub fn gauss(&mut self) -> f64 {
        let b = self.rng.next_u64();
        let s = (b & 0xffff) + ((b >> 16) & 0xffff) + ((b >> 32) & 0xffff) + (b >> 48);
        // Each term is uniform on 0..65535: mean 32767.5, variance (65536^2 - 1) / 12.
        let x = (s as f64 + 2.0) / 65536.0 - 2.0;
        x * 1.732_050_807_568_877_2
    }

    /// Direct access to the generator (start-up use only).
    pub fn rng(&mut self) -> &mut impl Rng {
        &mut self.rng
    }
}
