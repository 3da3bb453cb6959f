//! Numbers as a reader wants them in a message or a table: a few significant digits, never
//! a 300-digit integer part or a `0.0000` that hides a small but non-zero value.

/// `x` with at most `digits` significant digits (at least 1): positional between 1e-4 and
/// 1e6 with trailing zeros dropped (`0.14`, `1.5467`, `250`), scientific outside
/// (`1.2e-7`, `3.4e300`); `0` and non-finite values as Rust writes them.
pub fn significant(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let magnitude = x.abs().log10().floor() as i32;
    if (-4..6).contains(&magnitude) {
        let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
        let text = format!("{x:.decimals$}");
        let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
        // Rounding up to the next power of ten (9.99996 at 4 digits) stays short too.
        text.to_string()
    } else {
        let text = format!("{x:.prec$e}", prec = digits - 1);
        match text.split_once('e') {
            Some((mantissa, exponent)) if mantissa.contains('.') => {
                format!("{}e{exponent}", mantissa.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => text,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn a_few_digits_whatever_the_magnitude() {
        assert_eq!(significant(0.13999999999999999, 10), "0.14");
        assert_eq!(significant(1.546712, 5), "1.5467");
        assert_eq!(significant(0.00012346, 4), "0.0001235");
        assert_eq!(significant(0.5 * 1.0000003e-5, 4), "5e-6");
        assert_eq!(significant(1e300 / 3.0, 4), "3.333e299");
        assert_eq!(significant(250.0, 4), "250");
        assert_eq!(significant(-0.25, 4), "-0.25");
        assert_eq!(significant(0.0, 4), "0");
        assert_eq!(significant(f64::NAN, 4), "NaN");
    }
}
