//! Numbers as people read them: plain decimals with a sensible number of significant digits,
//! integers as integers, scientific notation only for the very small or very large (residuals).

/// `x` to `sig` significant digits, in plain decimal for 1e-4 <= |x| < 1e7 (and 0), else as
/// `1.23e-13`.
pub fn plain(x: f64, sig: usize) -> String {
    let sig = sig.max(1);
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if (1e-4..1e7).contains(&a) {
        let decimals = (sig as i64 - 1 - a.log10().floor() as i64).max(0) as usize;
        let s = format!("{x:.decimals$}");
        // Rounding can carry into a new digit (9.9996 -> 10.000): one decimal too many then.
        if decimals > 0 && s.trim_start_matches('-').replace('.', "").trim_start_matches('0').len() > sig {
            return format!("{x:.0$}", decimals - 1);
        }
        s
    } else {
        format!("{x:.0$e}", sig - 1)
    }
}

/// An integer-valued `x` as an integer (`3`, not `3.0000e0`), anything else as [`plain`] to
/// `sig` digits.
pub fn auto(x: f64, sig: usize) -> String {
    if x.is_finite() && x.fract() == 0.0 && x.abs() < 1e15 { format!("{x:.0}") } else { plain(x, sig) }
}

/// `x` exactly (the shortest decimal that reads back as `x`), in plain decimal for
/// 1e-5 <= |x| < 1e16 (and 0), else in scientific notation: for CSV files.
pub fn exact(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e16).contains(&a) { format!("{x}") } else { format!("{x:e}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_auto_and_exact() {
        assert_eq!(plain(4.987865, 4), "4.988");
        assert_eq!(plain(-0.0123456, 3), "-0.0123");
        assert_eq!(plain(1234.5678, 6), "1234.57");
        assert_eq!(plain(9.9996, 4), "10.00");
        assert_eq!(plain(1.234e-13, 3), "1.23e-13");
        assert_eq!(plain(0.0, 3), "0");
        assert_eq!(auto(3.0, 4), "3");
        assert_eq!(auto(2.5, 4), "2.500");
        assert_eq!(exact(4.987865), "4.987865");
        assert_eq!(exact(1e-13), "1e-13");
        assert_eq!(exact(0.1).parse::<f64>().unwrap(), 0.1);
    }
}
