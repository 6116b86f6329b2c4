//! Numbers in messages: readable at any magnitude.

use core::fmt;

/// Displays an `f64` as a person reads it: plain for magnitudes in `[1e-4, 1e6)` (up to six
/// significant digits), in scientific notation otherwise (`1e300`, not 301 digits), and
/// `NaN`/`inf` as such.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        let a = x.abs();
        if !x.is_finite() || x == 0.0 {
            write!(f, "{x}")
        } else if (1e-4..1e6).contains(&a) {
            // Six significant digits, trailing zeros dropped.
            let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
            let s = format!("{x:.decimals$}");
            let s = if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.')
            } else {
                &s
            };
            f.write_str(s)
        } else {
            let s = format!("{x:.5e}");
            // 1.50000e300 -> 1.5e300
            match s.split_once('e') {
                Some((m, e)) if m.contains('.') => {
                    write!(f, "{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
                }
                _ => f.write_str(&s),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Num;

    #[test]
    fn readable_at_every_magnitude() {
        let cases = [
            (1e300, "1e300"),
            (-1.5e-300, "-1.5e-300"),
            (0.01, "0.01"),
            (1234.5678, "1234.57"),
            (0.1 + 0.2, "0.3"),
            (3.0, "3"),
            (2.5e6, "2.5e6"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
        ];
        for (x, want) in cases {
            assert_eq!(Num(x).to_string(), want, "{x:e}");
        }
    }
}
