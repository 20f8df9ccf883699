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
//! with a `-` for a negative value (`-0` for negative zero). [`zmij`] (a Schubfach formatter,
//! serde_json's own; issue 23 names it beside `ryu`, which measured 1.6x its instructions here)
//! gives the same shortest digits (the shortest string that parses back to the value, the
//! nearest one when several are) in its own layout (`1.0`, `1e-7`, `1e+16`); [`push_f64`] takes
//! its digits and exponent and lays them out as above (its positional text, `1e-5 <= |v| <
//! 1e16`, is `{}`'s but for an integer's `.0`, and is copied as is).
//!
//! One case differs: a tie. A non-integer `v = M 2^-k` (`M` odd) is exactly `M 5^k 10^-k`, whose
//! digits end in a 5; when those exact digits are one more than the shortest length `n`, the two
//! nearest `n`-digit strings are equally near. `{}` takes the one of larger magnitude
//! (`2^-25 = 2.98023223876953125e-8` is `0.000000029802322387695313`), ryu the even
//! one (`...312`; zmij's choice is not relied on). [`push_f64`] finds that case exactly (`M 5^k < 10^18` in 128-bit integers) and
//! writes the larger. The test below checks the result against `{}` on random bit patterns,
//! subnormals, integers and extreme exponents, and that the text parses back.

/// Appends the text `format!("{v}")` gives for a finite `v` (the caller handles non-finite).
#[inline]
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    let mut buf = zmij::Buffer::new();
    let s = buf.format_finite(v).as_bytes();
    let candidate = tie_candidate(v);
    // the common case (1e-5 <= |v| < 1e16, no tie possible): the positional text is `{}`'s
    // but for an integer's `.0`
    if candidate.is_none() && !s.contains(&b'e') {
        out.extend_from_slice(s.strip_suffix(b".0").unwrap_or(s));
        return;
    }
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    // the crate's text: mantissa `d[.ddd]` or `ddd.ddd` or `0.000ddd`, then optionally `e[-]xx`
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
    if let Some((exact, k)) = candidate.filter(|&(exact, _)| ties(exact, n - start)) {
        // the exact digits `exact` (one more than the shortest), times 10^-k: round half up
        let up = exact / 10 + 1;
        let mut m = 0usize;
        let mut x = up;
        while x > 0 {
            digits[m] = b'0' + (x % 10) as u8;
            x /= 10;
            m += 1;
        }
        digits[..m].reverse();
        n = m;
        start = 0;
        p = m as i32 + 1 - k;
        while n > 0 && digits[n - 1] == b'0' {
            n -= 1;
        }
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

/// `5^k`, `k = 0..=27` (`5^27 < 2^63`).
const POW5: [u64; 28] = {
    let mut t = [1u64; 28];
    let mut i = 1;
    while i < 28 {
        t[i] = t[i - 1] * 5;
        i += 1;
    }
    t
};

/// `10^i`, `i = 0..=18`.
const POW10: [u64; 19] = {
    let mut t = [1u64; 19];
    let mut i = 1;
    while i < 19 {
        t[i] = t[i - 1] * 10;
        i += 1;
    }
    t
};

/// `|v|`'s exact decimal digits as an integer `P = M 5^k` and `k` (`|v| = P 10^-k`), when `v` is
/// not an integer and `P < 10^18`: the only values whose nearest shortest strings can tie.
#[inline]
fn tie_candidate(v: f64) -> Option<(u64, i32)> {
    let bits = v.to_bits();
    let frac = bits & ((1u64 << 52) - 1);
    let ex = ((bits >> 52) & 0x7ff) as i32;
    let (m, e) = if ex == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), ex - 1075)
    };
    if m == 0 {
        return None;
    }
    let tz = m.trailing_zeros();
    let (m, e) = (m >> tz, e + tz as i32);
    // an integer has no tie; for k > 27, M 5^k > 10^18 has more digits than any shortest + 1
    if e >= 0 || -e > 27 {
        return None;
    }
    let k = -e;
    let exact = u128::from(m) * u128::from(POW5[k as usize]);
    u64::try_from(exact)
        .ok()
        .filter(|&p| p < POW10[18])
        .map(|p| (p, k))
}

/// Whether the exact digits `exact` are one more than the shortest length `n` (a tie).
#[inline]
fn ties(exact: u64, n: usize) -> bool {
    n < 18 && POW10[n] <= exact && exact < POW10[n + 1]
}

/// The exponent of `e[+-]xx` (at most three digits).
#[inline]
fn parse_exp(s: &[u8]) -> i32 {
    let (neg, s) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        Some((b'+', rest)) => (false, rest),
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
            f64::from_bits(0x000f_ffff_ffff_ffff), // the largest subnormal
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
