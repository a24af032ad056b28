//! The few numeric helpers every stage shares, defined once so they agree.

/// The median of `v` (reordered in place): the middle value, or the mean of the middle two for
/// an even count. `None` for an empty slice. NaNs sort last.
pub fn median(v: &mut [f64]) -> Option<f64> {
    let n = v.len();
    if n == 0 {
        return None;
    }
    let (below, &mut m, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return Some(m);
    }
    let lower = below.iter().copied().max_by(f64::total_cmp).expect("n ≥ 2");
    Some(0.5 * (lower + m))
}

/// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// SplitMix64's increment, the golden ratio in 64 bits.
pub const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64: tiny, seeded, the same on every platform.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN_GAMMA);
        mix64(self.0)
    }
}

/// Parses a range of sample indices: "A..B" (end exclusive) or a single index "A".
pub fn parse_range(s: &str) -> Result<std::ops::Range<usize>, String> {
    let bad =
        || format!("range '{s}': expected START..END (end exclusive, e.g. 0..1000) or one index");
    let num = |x: &str| x.trim().parse::<usize>().map_err(|_| bad());
    let r = match s.split_once("..") {
        Some((a, b)) => num(a)?..num(b)?,
        None => {
            let a = num(s)?;
            a..a + 1
        }
    };
    if r.is_empty() {
        return Err(format!("range '{s}' is empty"));
    }
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_takes_the_middle_or_the_mean_of_the_middle_two() {
        assert_eq!(median(&mut []), None);
        assert_eq!(median(&mut [3.0]), Some(3.0));
        assert_eq!(median(&mut [5.0, 1.0, 3.0]), Some(3.0));
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }

    #[test]
    fn ranges_take_both_forms_and_refuse_empty_ones() {
        assert_eq!(parse_range("10..20"), Ok(10..20));
        assert_eq!(parse_range("7"), Ok(7..8));
        assert!(parse_range("20..10").is_err());
        assert!(parse_range("3..3").is_err());
        assert!(parse_range("a..3").unwrap_err().contains("START..END"));
    }

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Reference values of SplitMix64 seeded with 0 (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
    }
}
