//! Fixed-length number arrays that reject extra elements (serde's `[T; N]` lets a TOML
//! deserialiser drop them silently: `gravity = [0, -9.81, 0, 1]` would be accepted).

use serde::de::{Deserialize, Deserializer, Error, SeqAccess, Visitor};
use vsim_math::Real;

/// `N` numbers, exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fixed<const N: usize>(pub [Real; N]);

impl<const N: usize> Default for Fixed<N> {
    fn default() -> Self {
        Self([0.0; N])
    }
}

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const N: usize>;
        impl<'de, const N: usize> Visitor<'de> for V<N> {
            type Value = Fixed<N>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "an array of {N} numbers")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Fixed<N>, A::Error> {
                let mut out = [0.0; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                let mut n = N;
                while seq.next_element::<serde::de::IgnoredAny>()?.is_some() {
                    n += 1;
                }
                if n > N {
                    return Err(A::Error::invalid_length(n, &self));
                }
                Ok(Fixed(out))
            }
        }
        d.deserialize_seq(V::<N>)
    }
}
