//! The kernels' length contract. Every slice a kernel reads or writes has the length its
//! shape states: an image's shapes are checked once, at boot (`Image::new_checked`), and
//! the working memory is sized by `tessera_shared::limits`, so inside the kernels a
//! shorter slice can only be a caller's bug. Debug builds — every test — stop on it
//! (`debug_assert!`, "kernel contract"); release builds, which must never panic on the
//! device, read or write the slice only as far as it reaches (missing inputs count as 0).

use core::ops::Range;

/// `range` clipped to a slice of `len` (empty when it starts past the end).
#[track_caller]
fn clipped(range: Range<usize>, len: usize) -> Range<usize> {
    debug_assert!(
        range.start <= range.end && range.end <= len,
        "kernel contract: {range:?} of a slice of {len}"
    );
    let end = range.end.min(len);
    range.start.min(end)..end
}

/// `s[range]`; the contract: `range` lies inside `s`.
#[track_caller]
pub(crate) fn span<T>(s: &[T], range: Range<usize>) -> &[T] {
    s.get(clipped(range, s.len())).unwrap_or_default()
}

/// `s[range]`, mutable; the contract: `range` lies inside `s`.
#[track_caller]
pub(crate) fn span_mut<T>(s: &mut [T], range: Range<usize>) -> &mut [T] {
    let range = clipped(range, s.len());
    s.get_mut(range).unwrap_or_default()
}

/// The value a checked parameter holds at its index; the contract: it is there.
#[track_caller]
pub(crate) fn present(value: Option<f32>) -> f32 {
    debug_assert!(value.is_some(), "kernel contract: a parameter index past its end");
    value.unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_contract_accesses_are_plain_slices() {
        let v = [1, 2, 3, 4];
        assert_eq!(span(&v, 1..3), &[2, 3]);
        let mut w = [0; 4];
        span_mut(&mut w, 0..2).fill(7);
        assert_eq!(w, [7, 7, 0, 0]);
        assert_eq!(present(Some(2.5)), 2.5);
    }

    /// Debug builds (tests) stop on a broken contract; release builds read as far as the
    /// slice reaches.
    #[test]
    #[cfg_attr(debug_assertions, should_panic(expected = "kernel contract"))]
    fn a_broken_contract_stops_debug_builds_and_clips_in_release() {
        assert_eq!(span(&[1, 2], 1..5), &[2]);
        assert!(span(&[1, 2], 4..5).is_empty());
        assert_eq!(present(None), 0.0);
    }
}
