//! Value parsers for numeric command-line flags, and the exit code of what they refuse.
//!
//! A value that is a number outside the range the simulator supports (NaN and ±∞
//! included) is a refused input: `tessera-sim` prints one line naming the flag, the value
//! and the range (`error: --dropout 1.5: must be within 0 to 1`) and exits 1, as for a
//! bad scenario file. A text that is not a number of the flag's kind (`--steps ten`,
//! `--steps 1.5`) is a malformed command line, like an unknown flag: clap's usage message
//! and exit 2. Nothing is clamped or ignored later.

use core::fmt;
use core::ops::RangeInclusive;

use clap::error::{ContextKind, ContextValue, ErrorKind};

/// Why a numeric flag's value was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FlagValueError {
    /// The text is not a number of the flag's kind: a usage error.
    NotANumber(String),
    /// A number outside the flag's range: a refused input; the text says the range.
    OutOfRange(String),
}

impl fmt::Display for FlagValueError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FlagValueError::NotANumber(m) | FlagValueError::OutOfRange(m) => f.write_str(m),
        }
    }
}

impl core::error::Error for FlagValueError {}

/// A parser of `f32` values within `range` (inclusive, finite), `unit` appended to the
/// range in the message.
pub fn f32_within(
    range: RangeInclusive<f32>,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f32, FlagValueError> + Clone + Send + Sync + 'static {
    move |text| {
        let v: f32 = text
            .trim()
            .parse()
            .map_err(|_| FlagValueError::NotANumber(format!("`{text}` is not a number")))?;
        if range.contains(&v) {
            Ok(v)
        } else {
            Err(FlagValueError::OutOfRange(format!(
                "must be within {} to {}{unit}",
                range.start(),
                range.end()
            )))
        }
    }
}

/// A parser of whole numbers within `range` (inclusive): any integer text is read, so a
/// negative or too large number is out of range rather than malformed.
pub fn integer_within<T>(
    range: RangeInclusive<T>,
) -> impl Fn(&str) -> Result<T, FlagValueError> + Clone + Send + Sync + 'static
where
    T: Copy + PartialOrd + fmt::Display + TryFrom<i128> + Send + Sync + 'static,
{
    move |text| {
        let t = text.trim();
        let digits = t.strip_prefix(['+', '-']).unwrap_or(t);
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return Err(FlagValueError::NotANumber(format!("`{text}` is not a whole number")));
        }
        // Beyond i128 is out of every range too.
        match t.parse::<i128>().ok().and_then(|v| T::try_from(v).ok()) {
            Some(v) if range.contains(&v) => Ok(v),
            _ => Err(FlagValueError::OutOfRange(format!(
                "must be within {} to {}",
                range.start(),
                range.end()
            ))),
        }
    }
}

/// The one-line message of a clap error that is a refused input (a number outside its
/// flag's range, from these parsers): `--flag VALUE: why`. `None` for a malformed
/// command line, which clap reports itself with exit code 2.
pub fn refused_value(e: &clap::Error) -> Option<String> {
    if e.kind() != ErrorKind::ValueValidation {
        return None;
    }
    let source = core::error::Error::source(e)?;
    let FlagValueError::OutOfRange(why) = source.downcast_ref::<FlagValueError>()? else {
        return None;
    };
    let context = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => s.as_str(),
        _ => "",
    };
    // The argument reads `--dropout <DROPOUT>`: keep the flag.
    let flag = context(ContextKind::InvalidArg).split_whitespace().next().unwrap_or("");
    Some(format!("{flag} {}: {why}", context(ContextKind::InvalidValue)))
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
            assert_eq!(e, FlagValueError::OutOfRange("must be within 0 to 1".into()), "{bad}");
        }
        assert!(matches!(p("half"), Err(FlagValueError::NotANumber(m)) if m.contains("half")));
        let t = integer_within(1..=100_000u32);
        assert_eq!(t("300"), Ok(300));
        let huge = "99999999999999999999999999999999999999999";
        for bad in ["0", "100001", "4294967295", "4294967296", "-1", huge] {
            let e = t(bad).unwrap_err();
            assert_eq!(e, FlagValueError::OutOfRange("must be within 1 to 100000".into()), "{bad}");
        }
        for bad in ["ten", "1.5", "1e3", "-", "", "0x10"] {
            assert!(matches!(t(bad), Err(FlagValueError::NotANumber(_))), "{bad}");
        }
        assert_eq!(integer_within(0..=u64::MAX)("18446744073709551615"), Ok(u64::MAX));
    }

    #[test]
    fn only_a_number_out_of_range_is_a_refused_input() {
        use clap::Parser;
        #[derive(Parser, Debug)]
        struct Cli {
            #[arg(long, allow_hyphen_values = true, value_parser = f32_within(0.0..=1.0, ""))]
            dropout: Option<f32>,
        }
        let e = Cli::try_parse_from(["x", "--dropout", "1.5"]).unwrap_err();
        assert_eq!(refused_value(&e).as_deref(), Some("--dropout 1.5: must be within 0 to 1"));
        for malformed in [&["x", "--dropout", "half"][..], &["x", "--bogus"], &["x", "--dropout"]] {
            let e = Cli::try_parse_from(malformed).unwrap_err();
            assert_eq!(refused_value(&e), None, "{malformed:?}");
        }
    }
}
