//! The deterministic per-sample random number generator.
//!
//! Every camera sample owns a generator seeded from `(seed, pixel, sample index)`, so
//! an image depends on the seed only, never on thread count, tile order or how many
//! passes produced it (SPEC section 5).

/// PCG32 (XSH-RR output, 64-bit LCG state): small, fast and statistically sound for
/// Monte Carlo work.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

const PCG_MULT: u64 = 6364136223846793005;

/// SplitMix64 finaliser: decorrelates nearby integer keys.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator with the given state and stream.
    #[inline]
    pub fn new(seed: u64, stream: u64) -> Self {
        // PCG's seeding (state 0, a step, add the seed, a step), its two LCG steps
        // folded: from 0 the first step gives `inc`.
        let inc = (stream << 1) | 1;
        Rng {
            state: inc
                .wrapping_add(seed)
                .wrapping_mul(PCG_MULT)
                .wrapping_add(inc),
            inc,
        }
    }

    /// The generator of sample `sample` of pixel `pixel` under the user's `seed`.
    #[inline]
    pub fn for_sample(seed: u64, pixel: u64, sample: u64) -> Self {
        let key = mix64(seed ^ mix64(pixel.wrapping_add(0x9e3779b97f4a7c15)));
        Rng::new(mix64(key ^ sample.wrapping_mul(0xd1b54a32d192ed03)), key)
    }

    /// Next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`, with 24 bits of precision.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Uniform in `[0, 1)`, with 53 bits of precision.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A standard exponential variate (optical depth to the next collision):
    /// `−ln(1 − ξ)`, always finite and positive.
    #[inline]
    pub fn exponential(&mut self) -> f32 {
        // Ziggurat (Marsaglia & Tsang 2000): one 32-bit draw and a table comparison
        // in 98.9 % of calls; exact (rejection), not an approximation of ln.
        let z = ziggurat();
        loop {
            let u = self.next_u32();
            let i = (u & 0xff) as usize;
            let j = u >> 8;
            if j < z.k[i] {
                return (j as f32 + 0.5) * z.w[i];
            }
            if let Some(x) = self.exponential_slow(z, i, j) {
                return x;
            }
        }
    }

    /// The ziggurat's base strip tail and wedges.
    #[cold]
    fn exponential_slow(&mut self, z: &Ziggurat, i: usize, j: u32) -> Option<f32> {
        if i == 0 {
            // The tail beyond r, by memorylessness r + Exp(1).
            return Some(ZIG_R - (1.0 - self.next_f32() + 0.5 / 16_777_216.0).ln());
        }
        let x = (j as f32 + 0.5) * z.w[i];
        let y = z.f[i] + self.next_f32() * (z.f[i - 1] - z.f[i]);
        (y < (-x).exp()).then_some(x)
    }
}

/// Start of the ziggurat's tail for 256 layers of the exponential density.
const ZIG_R: f32 = 7.697_117_5;

/// The tables of a 256-layer ziggurat for `e^{−x}`, on 24-bit draws.
struct Ziggurat {
    k: [u32; 256],
    w: [f32; 256],
    f: [f32; 256],
}

/// The tables, built on first use. Inlined: every exponential asks for them, and the
/// ready case is one load and a compare (a call per draw was 1.4 % of the brain's
/// instructions).
#[inline]
fn ziggurat() -> &'static Ziggurat {
    static Z: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    Z.get_or_init(|| {
        // Marsaglia & Tsang's set-up, in f64, for values j ∈ [0, 2^24).
        let m = 16_777_216.0f64;
        let mut de = 7.697_117_470_131_487f64;
        let ve = 3.949_659_822_581_572e-3f64;
        let mut te = de;
        let q = ve / (-de).exp();
        let mut z = Ziggurat {
            k: [0; 256],
            w: [0.0; 256],
            f: [0.0; 256],
        };
        z.k[0] = ((de / q) * m) as u32;
        z.k[1] = 0;
        z.w[0] = (q / m) as f32;
        z.w[255] = (de / m) as f32;
        z.f[0] = 1.0;
        z.f[255] = (-de).exp() as f32;
        for i in (1..255).rev() {
            de = -(ve / de + (-de).exp()).ln();
            z.k[i + 1] = ((de / te) * m) as u32;
            te = de;
            z.f[i] = (-de).exp() as f32;
            z.w[i] = (de / m) as f32;
        }
        z
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_moments() {
        let mut r = Rng::for_sample(7, 3, 1);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let x = r.next_f32() as f64;
            assert!((0.0..1.0).contains(&x));
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "{var}");
    }

    #[test]
    fn exponential_mean_is_one() {
        let mut r = Rng::for_sample(1, 2, 3);
        let n = 200_000;
        let m: f64 = (0..n).map(|_| r.exponential() as f64).sum::<f64>() / n as f64;
        assert!((m - 1.0).abs() < 0.01, "{m}");
    }

    #[test]
    fn exponential_cdf_matches() {
        // Empirical CDF at points across the layers, the wedges and the tail.
        let mut r = Rng::for_sample(4, 5, 6);
        let n = 400_000;
        let xs: Vec<f32> = (0..n).map(|_| r.exponential()).collect();
        assert!(xs.iter().all(|&x| x > 0.0 && x.is_finite()));
        for t in [0.01f64, 0.1, 0.5, 1.0, 2.0, 4.0, 7.0, 8.0, 10.0] {
            let p = 1.0 - (-t).exp();
            let k = xs.iter().filter(|&&x| (x as f64) <= t).count() as f64 / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-7);
            assert!((k - p).abs() < 4.5 * se, "P(X <= {t}) = {k}, want {p}");
        }
    }

    /// The folded seeding is PCG's own: state 0, a step, the seed added, a step.
    #[test]
    fn seeding_is_pcg_seeding() {
        for (seed, stream) in [(0u64, 0u64), (1, 2), (u64::MAX, 12345), (0xdead, u64::MAX)] {
            let mut reference = Rng {
                state: 0,
                inc: (stream << 1) | 1,
            };
            reference.next_u32();
            reference.state = reference.state.wrapping_add(seed);
            reference.next_u32();
            let r = Rng::new(seed, stream);
            assert_eq!((r.state, r.inc), (reference.state, reference.inc));
        }
    }

    #[test]
    fn streams_differ_per_pixel_and_sample() {
        let a = Rng::for_sample(0, 0, 0).next_u32();
        let b = Rng::for_sample(0, 1, 0).next_u32();
        let c = Rng::for_sample(0, 0, 1).next_u32();
        let d = Rng::for_sample(1, 0, 0).next_u32();
        assert!(a != b && a != c && a != d && b != c);
        assert_eq!(a, Rng::for_sample(0, 0, 0).next_u32());
    }
}
