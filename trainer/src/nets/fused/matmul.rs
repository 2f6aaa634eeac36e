//! Row-major f32 matrix products on one thread, through `gemm` (the kernels burn's flex
//! backend calls), with either operand read as stored or transposed.

/// How a GEMM operand is read from its row-major buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Read {
    /// The buffer is the operand itself.
    AsStored,
    /// The buffer holds the operand's transpose.
    Transposed,
}

impl Read {
    /// `(column stride, row stride)` of an operand of `cols` columns read this way.
    fn strides(self, rows: usize, cols: usize) -> (isize, isize) {
        match self {
            Self::AsStored => (1, cols as isize),
            Self::Transposed => (rows as isize, 1),
        }
    }
}

/// `out = lhs · rhs` (or `out += lhs · rhs` with `accumulate`) with `lhs` `[m × k]`, `rhs`
/// `[k × n]` as read, and `out` `[m × n]` row-major. An empty product (`k = 0`) leaves
/// `out` as it was when accumulating and zeroes it otherwise.
///
/// # Panics
/// If a buffer is shorter than its operand.
pub fn matmul(
    out: &mut [f32],
    (lhs, lhs_read): (&[f32], Read),
    (rhs, rhs_read): (&[f32], Read),
    [m, k, n]: [usize; 3],
    accumulate: bool,
) {
    assert!(lhs.len() >= m * k && rhs.len() >= k * n && out.len() >= m * n, "operand too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            out[..m * n].fill(0.0);
        }
        return;
    }
    let (lhs_cs, lhs_rs) = lhs_read.strides(m, k);
    let (rhs_cs, rhs_rs) = rhs_read.strides(k, n);
    // SAFETY: the assertion above keeps every element the strides reach in bounds (an
    // `[r × c]` operand read as stored spans `r·c` elements, read transposed the same), and
    // `out` is a unique borrow, so it aliases neither operand.
    #[allow(unsafe_code)]
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_cs,
            lhs_rs,
            rhs.as_ptr(),
            rhs_cs,
            rhs_rs,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reading_gives_the_product_by_hand() {
        // a = [[1, 2, 3], [4, 5, 6]] (2 × 3), b = [[1, 0], [0, 1], [1, 1]] (3 × 2):
        // a·b = [[4, 5], [10, 11]].
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let a_t = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
        let b = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
        let b_t = [1.0, 0.0, 1.0, 0.0, 1.0, 1.0];
        let expected = [4.0, 5.0, 10.0, 11.0];
        for (lhs, rhs) in [
            ((&a[..], Read::AsStored), (&b[..], Read::AsStored)),
            ((&a_t[..], Read::Transposed), (&b[..], Read::AsStored)),
            ((&a[..], Read::AsStored), (&b_t[..], Read::Transposed)),
            ((&a_t[..], Read::Transposed), (&b_t[..], Read::Transposed)),
        ] {
            let mut out = [9.0; 4];
            matmul(&mut out, lhs, rhs, [2, 3, 2], false);
            assert_eq!(out, expected);
            matmul(&mut out, lhs, rhs, [2, 3, 2], true);
            assert_eq!(out, expected.map(|x| 2.0 * x));
        }
        let mut out = [9.0; 4];
        matmul(&mut out, (&[], Read::AsStored), (&[], Read::AsStored), [2, 0, 2], true);
        assert_eq!(out, [9.0; 4]);
        matmul(&mut out, (&[], Read::AsStored), (&[], Read::AsStored), [2, 0, 2], false);
        assert_eq!(out, [0.0; 4]);
    }
}
