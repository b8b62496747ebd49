//! Restarts: the pseudo-random in-limit poses a stalled `limit-aware` run tries next, and
//! the seeded generator the crate uses wherever it needs one (restarts, the benchmark's
//! targets).

use std::f64::consts::{PI, TAU};

use super::chain::{Chain, Limits, Point};

/// A pseudo-random in-limit pose for restart number `k`, the same for the same target and
/// `k` (so runs are reproducible). Unlimited joints draw from [−π, π].
pub(super) fn restart_pose(
    chain: &Chain,
    target: Point,
    k: u32,
    constraints: bool,
    angles: &mut [f64],
) {
    let mut rng = SplitMix64::new(
        target.x.to_bits() ^ target.y.to_bits().rotate_left(29) ^ (u64::from(k) << 48),
    );
    draw_pose(chain, &mut rng, constraints, angles);
}

/// A pose drawn from `rng`, each angle uniform over its joint's range (one turn of it where
/// the range is wider or unbounded): the tips of such poses are the targets the tests and
/// the benchmark know to be reachable.
pub fn random_pose(chain: &Chain, rng: &mut SplitMix64) -> Vec<f64> {
    let mut angles = vec![0.0; chain.len()];
    draw_pose(chain, rng, true, &mut angles);
    angles
}

/// Each of `angles` drawn from `rng`: within its joint's range (see [`draw_range`]) when
/// `constraints` is on, else from [−π, π].
fn draw_pose(chain: &Chain, rng: &mut SplitMix64, constraints: bool, angles: &mut [f64]) {
    for (angle, link) in angles.iter_mut().zip(&chain.links) {
        let unit = rng.next_f64();
        let (lo, hi) = if constraints {
            draw_range(link.limits)
        } else {
            (-PI, PI)
        };
        *angle = if lo <= hi {
            lo + unit * (hi - lo)
        } else {
            link.limits.clamp(0.0)
        };
    }
}

/// Where a restart draws a joint's angle from: its whole range, or one turn of it — around
/// its middle, or from its finite end — where the range is wider than a turn or unbounded
/// (a chain measured from a hierarchy has ranges around its rest directions, anywhere on
/// the circle, not only around 0).
pub(super) fn draw_range(limits: Limits) -> (f64, f64) {
    let (min, max) = (limits.min, limits.max);
    match (min.is_finite(), max.is_finite()) {
        (true, true) if max - min <= TAU => (min, max),
        (true, true) => {
            let mid = 0.5 * (min + max);
            (mid - PI, mid + PI)
        }
        (true, false) => (min, min + TAU),
        (false, true) => (max - TAU, max),
        (false, false) => (-PI, PI),
    }
}

/// SplitMix64 (Steele, Lea and Flood): a tiny seeded generator whose every seed, 0 included,
/// gives a well-mixed stream. Reproducible, not cryptographic.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in [0, 1), uniform to 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A number in [`lo`, `hi`).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restarts_draw_from_the_whole_range_wherever_it_lies() {
        // A joint hanging down from its parent: its range lies around π, not 0.
        let around_pi = Limits {
            min: PI - 2.9,
            max: PI + 2.9,
        };
        assert_eq!(draw_range(around_pi), (around_pi.min, around_pi.max));
        let report = Limits::from_degrees(-100.0, 80.0);
        assert_eq!(draw_range(report), (report.min, report.max));
        let wide = Limits::from_degrees(-360.0, 360.0);
        assert_eq!(draw_range(wide), (-PI, PI));
        assert_eq!(draw_range(Limits::FREE), (-PI, PI));
        let from_one_end = Limits {
            min: 1.0,
            max: f64::INFINITY,
        };
        assert_eq!(draw_range(from_one_end), (1.0, 1.0 + TAU));
    }
}
