//! Numbers for people: an estimate with as many digits as its standard error supports,
//! counts with their nouns. JSON output keeps every bit; this is only for the eye.

use std::io::Write;

use serde_json::json;

/// `value` to `digits` significant digits, trailing zeros dropped (`500`, `0.0123`);
/// in scientific notation below 10⁻⁴ and from 10¹⁵ (`-3.0e-19`); zero without a sign.
pub fn significant(value: f64, digits: i32) -> String {
    if value == 0.0 {
        return "0".into();
    }
    if !value.is_finite() {
        return format!("{value}");
    }
    let magnitude = value.abs().log10().floor() as i32;
    if !(-4..15).contains(&magnitude) {
        let mantissa = (digits - 1).max(0) as usize;
        return format!("{value:.mantissa$e}");
    }
    let decimals = (digits - 1 - magnitude).clamp(0, 15) as usize;
    let text = format!("{value:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// `V̂ ± s.e.` with the standard error to two or three significant digits and V̂ to the
/// same decimal place (`183.2 ± 13.8`, `499.560 ± 0.153`); `500 ± 0` when every
/// scenario paid the same; V̂ alone (6 digits) without a standard error.
pub fn estimate(value: f64, standard_error: Option<f64>) -> String {
    match standard_error {
        Some(se) if se > 0.0 && se.is_finite() && value.is_finite() => {
            let place = 2 - se.log10().floor() as i32;
            if !(0..=15).contains(&place) {
                // Errors from 1000 up or below 1e-13: both in the error's power of ten,
                // the error to three digits.
                let exponent = -place + 2;
                let scale = 10f64.powi(exponent);
                return format!(
                    "{:.2}e{exponent} ± {:.2}e{exponent}",
                    value / scale,
                    se / scale
                );
            }
            let decimals = place as usize;
            format!("{value:.decimals$} ± {se:.decimals$}")
        }
        Some(0.0) => format!("{} ± 0", significant(value, 6)),
        _ => significant(value, 6),
    }
}

/// `1 worker`, `2 workers`.
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// Writes a line for the user on stderr. A closed or full stderr (`2>/dev/full`) must
/// not stop a run: the line is dropped.
pub(crate) fn tell_user(line: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The number as JSON, or null when it is not finite.
pub(crate) fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimates_show_the_digits_their_error_supports() {
        assert_eq!(estimate(183.2, Some(13.77461433216916)), "183.2 ± 13.8");
        assert_eq!(estimate(499.5603, Some(0.15251)), "499.560 ± 0.153");
        assert_eq!(estimate(500.0, Some(0.0)), "500 ± 0");
        assert_eq!(estimate(-0.4926961, None), "-0.492696");
        assert_eq!(estimate(-73029.4, Some(1234.6)), "-73.03e3 ± 1.23e3");
        assert_eq!(estimate(-3.0e-19, Some(4.0e-20)), "-30.00e-20 ± 4.00e-20");
        assert_eq!(estimate(-0.0, None), "0");
        assert_eq!(estimate(-3.0e-19, None), "-3.00000e-19");
        assert_eq!(count(1, "worker"), "1 worker");
        assert_eq!(count(3, "thread"), "3 threads");
    }
}
