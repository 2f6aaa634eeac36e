//! Fixed-size arrays read from a file refuse lists of any other length: serde's own
//! `[T; N]` stops after N elements, and a TOML reader then drops the rest silently
//! (`position = [0, 8, 3.8, 1]` would load as `[0, 8, 3.8]`).
//!
//! Use as `#[serde(deserialize_with = "crate::exact_len::array")]` on an `[f32; N]` field.

use core::fmt;
use core::marker::PhantomData;

use serde::de::{Deserializer, Error, SeqAccess, Visitor};

/// Deserializes exactly N numbers; fewer or more is an error that says how many.
pub(crate) fn array<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f32; N], D::Error> {
    struct Exact<const N: usize>(PhantomData<[f32; N]>);

    impl<'de, const N: usize> Visitor<'de> for Exact<N> {
        type Value = [f32; N];

        fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "a list of exactly {N} numbers")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f32; N], A::Error> {
            let mut out = [0.0; N];
            for (i, v) in out.iter_mut().enumerate() {
                *v = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            let mut len = N;
            while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                len += 1;
            }
            if len != N {
                return Err(A::Error::invalid_length(len, &self));
            }
            Ok(out)
        }
    }

    d.deserialize_tuple(N, Exact::<N>(PhantomData))
}
