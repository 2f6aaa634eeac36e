//! Value parsers for numeric command-line flags: a value that is not a finite number in
//! the range the simulator supports is refused while parsing, with the value and the
//! range (clap adds the flag's name), instead of being clamped or ignored later.

use core::ops::RangeInclusive;

/// A parser of `f32` values within `range` (inclusive), `unit` appended to the message.
pub fn f32_within(
    range: RangeInclusive<f32>,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f32, String> + Clone + Send + Sync + 'static {
    move |text| {
        let v: f32 = text.trim().parse().map_err(|_| format!("`{text}` is not a number"))?;
        if range.contains(&v) {
            Ok(v)
        } else {
            Err(format!(
                "{text} is outside {}–{}{unit} (finite values only)",
                range.start(),
                range.end()
            ))
        }
    }
}

/// A parser of `u32` values within `range` (inclusive).
pub fn u32_within(
    range: RangeInclusive<u32>,
) -> impl Fn(&str) -> Result<u32, String> + Clone + Send + Sync + 'static {
    move |text| {
        let v: u32 = text.trim().parse().map_err(|_| format!("`{text}` is not a whole number"))?;
        if range.contains(&v) {
            Ok(v)
        } else {
            Err(format!("{v} is outside {}–{}", range.start(), range.end()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_outside_the_range_or_not_finite_are_refused_with_the_range() {
        let p = f32_within(0.0..=1.0, "");
        assert_eq!(p("0.25"), Ok(0.25));
        assert_eq!(p("1"), Ok(1.0));
        for bad in ["1.5", "-0.5", "nan", "inf", "-inf", "1e39"] {
            let e = p(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("0–1"), "{bad}: {e}");
        }
        assert!(p("half").unwrap_err().contains("not a number"));
        let t = u32_within(1..=100_000);
        assert_eq!(t("300"), Ok(300));
        assert!(t("0").unwrap_err().contains("1–100000"));
        assert!(t("4294967295").unwrap_err().contains("outside"));
        assert!(t("-1").unwrap_err().contains("not a whole number"));
    }
}
