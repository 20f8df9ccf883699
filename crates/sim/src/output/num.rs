//! Fast number text for the CSV writers, byte for byte Rust's `{}` of `f64`.
//!
//! `{}` of a finite `f64` is its shortest round-trip decimal digits `d_1 .. d_n` with decimal
//! exponent `p` (the value is `0.d_1..d_n x 10^p`), laid out without an exponent and without a
//! trailing `.0`:
//! ```text
//!   p <= 0      :  0.00..0d_1..d_n     (-p zeros after the point)
//!   0 < p < n   :  d_1..d_p.d_(p+1)..d_n
//!   p >= n      :  d_1..d_n00..0       (p - n zeros)
//! ```
//! with a `-` for a negative value (`-0` for negative zero). [`ryu`] gives the same shortest
//! digits (the shortest string that parses back to the value, the nearest one when several
//! are) in its own layout (`1.0`, `1e-7`, `1.2345e16`); [`push_f64`] takes its digits and exponent
//! and lays them out as above. The test below checks the two against each other on random bit
//! patterns, subnormals, integers and extreme exponents, and that the text parses back.

/// Appends the text `format!("{v}")` gives for a finite `v` (the caller handles non-finite).
#[inline]
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    let mut buf = ryu::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    // ryu's text: mantissa `d[.ddd]` or `ddd.ddd` or `0.000ddd`, then optionally `e[-]xx`
    let (mant, exp) = match s.iter().position(|&c| c == b'e') {
        Some(i) => (&s[..i], parse_exp(&s[i + 1..])),
        None => (s, 0),
    };
    // the digits without the point, and how many of them precede it
    let mut digits = [0u8; 24];
    let mut n = 0usize;
    let mut before_point = mant.len() as i32;
    for (i, &c) in mant.iter().enumerate() {
        if c == b'.' {
            before_point = i as i32;
        } else if n < digits.len() {
            digits[n] = c;
            n += 1;
        }
    }
    // leading zeros move the point; trailing zeros are dropped (`1.0` -> `1`)
    let mut start = 0usize;
    let mut p = before_point + exp;
    while start < n && digits[start] == b'0' {
        start += 1;
        p -= 1;
    }
    while n > start && digits[n - 1] == b'0' {
        n -= 1;
    }
    if neg {
        out.push(b'-');
    }
    let d = &digits[start..n];
    if d.is_empty() {
        out.push(b'0');
        return;
    }
    let len = d.len() as i32;
    if p <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + (-p) as usize, b'0');
        out.extend_from_slice(d);
    } else if p < len {
        let (a, b) = d.split_at(p as usize);
        out.extend_from_slice(a);
        out.push(b'.');
        out.extend_from_slice(b);
    } else {
        out.extend_from_slice(d);
        out.resize(out.len() + (p - len) as usize, b'0');
    }
}

/// The exponent of ryu's `e[-]xx` (at most three digits).
#[inline]
fn parse_exp(s: &[u8]) -> i32 {
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    let e = s
        .iter()
        .fold(0i32, |a, &c| a * 10 + i32::from(c.wrapping_sub(b'0')));
    if neg { -e } else { e }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn ours(v: f64) -> String {
        let mut out = Vec::new();
        push_f64(&mut out, v);
        String::from_utf8(out).expect("ASCII")
    }

    /// Our text is `{}`'s, and it parses back to the same bits.
    fn check(v: f64) {
        if !v.is_finite() {
            return;
        }
        let std = format!("{v}");
        let fast = ours(v);
        assert_eq!(fast, std, "bits {:#018x}", v.to_bits());
        let back: f64 = fast.parse().expect("a number");
        assert_eq!(back.to_bits(), v.to_bits(), "{fast} parses back to {back}");
    }

    #[test]
    fn the_fast_text_is_rusts_on_random_bit_patterns() {
        // one ChaCha stream of the test's own (not one of the simulation's sources)
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_f10a7);
        for _ in 0..200_000 {
            check(f64::from_bits(rng.next_u64()));
        }
        // values of the outputs' kind: uniform in [-1e4, 1e4] and scaled by powers of ten
        for _ in 0..100_000 {
            let u = rng.next_u64() as f64 / u64::MAX as f64;
            let e = (rng.next_u32() % 41) as i32 - 20;
            check((2.0 * u - 1.0) * 1e4 * 10f64.powi(e));
        }
    }

    #[test]
    fn the_fast_text_is_rusts_on_edge_values() {
        let mut vals = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            1e-7,
            1e-5,
            1e15,
            1e16,
            1e17,
            1e21,
            1e22,
            1e23,
            123456789012345680.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            f64::EPSILON,
            5e-324,
            -5e-324,
            2.2250738585072009e-308,
            0.3,
            2.0f64.powi(53),
            2.0f64.powi(53) + 2.0,
            1.0 / 3.0,
            0.12,
            0.84,
            3600.0,
        ];
        // integers up to and past 2^53, every power of ten and of two
        for i in -2000i64..=2000 {
            vals.push(i as f64);
            vals.push(i as f64 * 1e9 + 7.0);
        }
        for e in -324..=308 {
            vals.push(10f64.powi(e));
            vals.push(-1.5 * 10f64.powi(e));
        }
        for e in -1074..=1023 {
            vals.push(2f64.powi(e));
        }
        // the subnormals' ends and a run of them
        for b in 1u64..2000 {
            vals.push(f64::from_bits(b));
            vals.push(f64::from_bits(0x000f_ffff_ffff_ffff - b));
        }
        for v in vals {
            check(v);
        }
    }
}
