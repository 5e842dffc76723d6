//! The logarithmic buckets the run's fixed-size histograms share (the per-stage tick times
//! of `stages.rs`, the realtime command ages of `run/staleness.rs`): exact below 16, then 8
//! buckets per power of two, so a bucket's value is within 6.25% of every sample in it.
//! Histograms over these buckets cost the same memory for a run of any length.

/// Sub-buckets per power of two (as bits): 8.
const SUB_BITS: u32 = 3;
const SUB: usize = 1 << SUB_BITS;

/// How many buckets hold every value below `2^top_bit` (larger ones share the last).
pub const fn buckets_below_bit(top_bit: usize) -> usize {
    (top_bit - SUB_BITS as usize + 1) * SUB
}

/// The bucket of `v` among `buckets`: one per value below 16, then [`SUB`] per power of
/// two; values past the last bucket land in it.
pub fn bucket(v: u64, buckets: usize) -> usize {
    if v < SUB as u64 {
        return v as usize;
    }
    let octave = 63 - v.leading_zeros();
    let shift = octave - SUB_BITS;
    let sub = ((v >> shift) as usize) & (SUB - 1);
    ((shift as usize + 1) * SUB + sub).min(buckets - 1)
}

/// The value bucket `b` stands for: itself where buckets are one wide, else its midpoint.
pub fn value(b: usize) -> f64 {
    if b < SUB {
        return b as f64;
    }
    let shift = (b / SUB - 1) as i32;
    let width = 2f64.powi(shift);
    let low = ((SUB + b % SUB) as f64) * width;
    if width <= 1.0 { low } else { low + width / 2.0 }
}

/// The `q` quantile (0..=1) of `samples` values whose bucket counts `count(b)` gives, for
/// `b` in `0..buckets`: the value of the bucket holding the sample of rank `ceil(q n)`, at
/// most `max`; 0 without samples.
pub fn quantile(
    samples: u64,
    max: u64,
    q: f64,
    buckets: usize,
    count: impl Fn(usize) -> u64,
) -> f64 {
    if samples == 0 {
        return 0.0;
    }
    let rank = ((q * samples as f64).ceil() as u64).clamp(1, samples);
    let mut seen = 0u64;
    for b in 0..buckets {
        seen += count(b);
        if seen >= rank {
            return value(b).min(max as f64);
        }
    }
    max as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_below_sixteen_are_exact_and_larger_ones_within_a_sixteenth() {
        let buckets = buckets_below_bit(64);
        let mut last = 0;
        for v in (0..100_000u64).chain([u64::MAX / 2, u64::MAX]) {
            let b = bucket(v, buckets);
            assert!(b >= last && b < buckets, "{v}: {b}");
            last = b;
            let got = value(b);
            if v < 16 {
                assert_eq!(got, v as f64);
            } else {
                assert!((got - v as f64).abs() <= v as f64 / 16.0, "{v}: {got}");
            }
        }
        let small = buckets_below_bit(40);
        assert_eq!(
            bucket(u64::MAX, small),
            small - 1,
            "beyond: the last bucket"
        );
    }
}
