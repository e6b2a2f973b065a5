//! The CSV series' numbers: `f64`s written exactly as `format!("{}", x)` writes them (the
//! shortest decimal that reads back to the same `f64`, in positional notation), a few times
//! faster. std's shortest formatting was half of the writer thread's work, and the writer the
//! end-to-end run's limit.
//!
//! The digits come from zmij's Schubfach (the crate serde_json formats with): its positional
//! output is `{}`'s, its exponent form is laid out as std does. Both pick, among the shortest decimals that read back, the one closest to `x`,
//! so they agree except where two are equally close — an exact tie, which zmij breaks to even
//! and std upwards (0.090671539306640625: zmij …062, std …063). A tie, or a shortest decimal on
//! the rounding interval's edge, needs `x`'s exact decimal expansion to be at most 18
//! significant digits long, which a value with a full mantissa never is; for those values
//! ([`may_tie`], with margin) std formats the number itself. Tested against `{}` on a million
//! values in the crate's tests (every bit pattern class, short binary fractions where the ties
//! are, specials); 3·10⁷ when it was written, no difference.
use std::io::Write;

/// Formats `f64`s as `{}` does, into a byte buffer.
pub(crate) struct Decimals {
    buffer: zmij::Buffer,
}

impl Decimals {
    pub(crate) fn new() -> Self {
        Decimals {
            buffer: zmij::Buffer::new(),
        }
    }

    /// Appends `x` as `format!("{}", x)` would write it.
    pub(crate) fn push(&mut self, out: &mut Vec<u8>, x: f64) {
        if may_tie(x) {
            // Writing into a Vec<u8> cannot fail.
            let _ = write!(out, "{x}");
            return;
        }
        let printed = self.buffer.format_finite(x).as_bytes();
        if !printed.contains(&b'e') {
            // Positional already: `d.ddd` or `0.000ddd`, as `{}` writes a non-integer.
            out.extend_from_slice(printed);
            return;
        }
        let (negative, printed) = match printed.split_first() {
            Some((b'-', rest)) => (true, rest),
            _ => (false, printed),
        };
        // zmij writes `d.ddd`, `0.000ddd` or `d.ddde±x`: its significant digits, the position
        // of its decimal point among them and an exponent.
        let mut digits = [0u8; 24];
        let (mut count, mut point, mut exponent) = (0usize, None, 0i32);
        for (i, &c) in printed.iter().enumerate() {
            match c {
                b'.' => point = Some(count),
                b'e' => {
                    exponent = parse_exponent(&printed[i + 1..]);
                    break;
                }
                _ => {
                    digits[count] = c;
                    count += 1;
                }
            }
        }
        let integer_digits = point.unwrap_or(count) as i32;
        let leading = digits[..count].iter().take_while(|&&d| d == b'0').count();
        let trailing = digits[leading..count]
            .iter()
            .rev()
            .take_while(|&&d| d == b'0')
            .count();
        let significant = &digits[leading..count - trailing];
        // The decimal point sits after `position` significant digits.
        let position = integer_digits - leading as i32 + exponent;
        let len = significant.len() as i32;
        if negative {
            out.push(b'-');
        }
        if position <= 0 {
            out.extend_from_slice(b"0.");
            out.resize(out.len() + (-position) as usize, b'0');
            out.extend_from_slice(significant);
        } else if position < len {
            let (whole, fraction) = significant.split_at(position as usize);
            out.extend_from_slice(whole);
            out.push(b'.');
            out.extend_from_slice(fraction);
        } else {
            out.extend_from_slice(significant);
            out.resize(out.len() + (position - len) as usize, b'0');
        }
    }
}

fn parse_exponent(text: &[u8]) -> i32 {
    let (sign, digits) = match text.split_first() {
        Some((b'-', rest)) => (-1, rest),
        Some((b'+', rest)) => (1, rest),
        _ => (1, text),
    };
    sign * digits
        .iter()
        .fold(0i32, |e, &d| e * 10 + i32::from(d - b'0'))
}

/// Whether `x` is zero, subnormal, not finite, an integer, or a binary fraction whose exact
/// decimal expansion may be short enough (≤ 20 significant digits, two more than a tie needs)
/// for zmij's and std's shortest decimals to differ: std writes those.
pub(crate) fn may_tie(x: f64) -> bool {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    if biased == 0 || biased == 0x7ff {
        return true;
    }
    let significand = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let exponent = biased - 1075; // x = significand · 2^exponent
                                  // x = odd · 2^k: k < 0 fractional binary digits, as many decimal ones.
    let k = exponent + significand.trailing_zeros() as i32;
    if k >= 0 {
        return true;
    }
    // ⌊log10 |x|⌋ is this or one more: ⌊e·log10 2⌋ = (e·78913) >> 18 for |e| < 1650.
    let decade = ((exponent + 52) * 78913) >> 18;
    // Significant digits of the exact expansion: −k fractional digits, less the leading zeros
    // of a value below 1, plus the integer digits of one above.
    -k + decade + 2 <= 20
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agrees(decimals: &mut Decimals, out: &mut Vec<u8>, x: f64) {
        out.clear();
        decimals.push(out, x);
        let std = format!("{x}");
        assert_eq!(
            std::str::from_utf8(out).unwrap(),
            std,
            "{x:e} (bits {:016x})",
            x.to_bits()
        );
    }

    #[test]
    fn writes_what_std_display_writes() {
        let mut decimals = Decimals::new();
        let mut out = Vec::new();
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut fast = 0;
        for i in 0..1_000_000u64 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let x = match i % 4 {
                // Any bit pattern: every exponent, NaNs, infinities, subnormals.
                0 => f64::from_bits(state),
                // Full mantissas at the magnitudes a run logs.
                1 => (state as f64 / u64::MAX as f64 - 0.5) * 10f64.powi((state % 17) as i32 - 8),
                // Short binary fractions, where the exact ties are.
                2 => ((state >> 11) % 100_000) as f64 / 2f64.powi((state % 48) as i32),
                // Integers and halves of every size.
                _ => ((state >> 11) as f64) * 2f64.powi((state % 80) as i32 - 40),
            };
            fast += usize::from(!may_tie(x));
            agrees(&mut decimals, &mut out, x);
        }
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            1e-7,
            1e21,
            1e300,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            5e-324,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.090_671_539_306_640_625,
            123_456_789.123_456_78,
        ] {
            agrees(&mut decimals, &mut out, x);
        }
        // The fast path is the one exercised: most values with a full mantissa take it.
        assert!(fast > 400_000, "only {fast} values took zmij's path");
    }
}
