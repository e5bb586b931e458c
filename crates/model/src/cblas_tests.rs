//! The CBLAS entry points against a plain loop, and row by row against themselves.

use super::*;

const ROW_MAJOR: c_int = 101;
const TRANS: c_int = 112;

/// A deterministic pseudo-random matrix of `len` entries in [-1, 1).
fn values(len: usize, seed: u64) -> Vec<f32> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..len)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 23) as f32) - 1.0
        })
        .collect()
}

/// Row-major `C = A·B` (`A: [m, k]`, `B: [k, n]`) through `cblas_sgemm`, with `A` and `B`
/// stored transposed when asked.
fn sgemm(m: usize, n: usize, k: usize, a: &[f32], b: &[f32], ta: bool, tb: bool) -> Vec<f32> {
    let stored = |x: &[f32], rows: usize, cols: usize, t: bool| -> (Vec<f32>, c_int, c_int) {
        if t {
            let tr = (0..rows * cols)
                .map(|e| x[(e % rows) * cols + e / rows])
                .collect();
            (tr, TRANS, rows as c_int)
        } else {
            (x.to_vec(), NO_TRANS, cols as c_int)
        }
    };
    let (a_s, op_a, lda) = stored(a, m, k, ta);
    let (b_s, op_b, ldb) = stored(b, k, n, tb);
    let mut c = vec![f32::NAN; m * n]; // β = 0: C must not be read
    let (mi, ni, ki) = (m as c_int, n as c_int, k as c_int);
    unsafe {
        cblas_sgemm(
            ROW_MAJOR,
            op_a,
            op_b,
            mi,
            ni,
            ki,
            1.0,
            a_s.as_ptr(),
            lda,
            b_s.as_ptr(),
            ldb,
            0.0,
            c.as_mut_ptr(),
            n as c_int,
        )
    };
    c
}

fn reference(m: usize, n: usize, k: usize, a: &[f32], b: &[f32]) -> Vec<f32> {
    let mut c = vec![0.0; m * n];
    for i in 0..m {
        for j in 0..n {
            let s: f64 = (0..k)
                .map(|d| a[i * k + d] as f64 * b[d * n + j] as f64)
                .sum();
            c[i * n + j] = s as f32;
        }
    }
    c
}

/// (n, k) pairs over every path of the module docs: plain loops, horizontal, packed, deep.
const SHAPES: [(usize, usize); 9] = [
    (1, 50),
    (128, 2),
    (3, 5),
    (8, 16),
    (16, 36),
    (40, 100),
    (64, 600),
    (130, 700),
    (200, 384),
];

#[test]
fn sgemm_matches_a_plain_loop_in_every_layout() {
    for (n, k) in SHAPES {
        for m in [1, 2, 9, 70] {
            let (a, b) = (values(m * k, 1), values(k * n, 2));
            let want = reference(m, n, k, &a, &b);
            for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
                let got = sgemm(m, n, k, &a, &b, ta, tb);
                let err = got
                    .iter()
                    .zip(&want)
                    .map(|(g, w)| (g - w).abs())
                    .fold(0.0, f32::max);
                assert!(
                    err < 1e-4 * k as f32,
                    "m {m} n {n} k {k} t {ta}/{tb}: {err}"
                );
            }
        }
    }
}

#[test]
fn each_row_is_computed_as_it_would_be_alone() {
    for (n, k) in SHAPES {
        let b = values(k * n, 3);
        for m in [2, 3, 5, 7, 17, 63, 64, 65, 130, 300] {
            let a = values(m * k, m as u64);
            for (ta, tb) in [(false, false), (false, true), (true, false)] {
                let together = sgemm(m, n, k, &a, &b, ta, tb);
                for i in [0, m / 2, m - 1] {
                    let alone = sgemm(1, n, k, &a[i * k..(i + 1) * k], &b, ta, tb);
                    assert_eq!(
                        &together[i * n..(i + 1) * n],
                        &alone[..],
                        "row {i} of {m}, n {n} k {k} t {ta}/{tb}"
                    );
                }
            }
        }
    }
}

#[test]
fn gemv_dot_and_beta_follow_blas() {
    let (m, n) = (5, 4);
    let a = values(m * n, 7);
    let x = values(n, 8);
    let mut y = vec![1.0f32; m];
    unsafe {
        cblas_sgemv(
            ROW_MAJOR,
            NO_TRANS,
            m as c_int,
            n as c_int,
            2.0,
            a.as_ptr(),
            n as c_int,
            x.as_ptr(),
            1,
            0.5,
            y.as_mut_ptr(),
            1,
        )
    };
    for (i, yi) in y.iter().enumerate() {
        let s: f32 = (0..n).map(|j| a[i * n + j] * x[j]).sum();
        assert!((yi - (2.0 * s + 0.5)).abs() < 1e-5);
    }
    // A negative increment walks the vector from its end.
    let d = unsafe {
        cblas_sdot(
            3,
            [1.0f32, 2.0, 3.0].as_ptr(),
            1,
            [1.0f32, 10.0, 100.0].as_ptr(),
            -1,
        )
    };
    assert_eq!(d, 100.0 + 20.0 + 3.0);
    // β ≠ 0 reads C; β = 0 ignores it (NaN there must not leak).
    let (a, b) = (values(3 * 20, 9), values(20 * 10, 10));
    let mut c = vec![1.0f32; 30];
    unsafe {
        cblas_sgemm(
            ROW_MAJOR,
            NO_TRANS,
            NO_TRANS,
            3,
            10,
            20,
            1.0,
            a.as_ptr(),
            20,
            b.as_ptr(),
            10,
            3.0,
            c.as_mut_ptr(),
            10,
        )
    };
    let want = reference(3, 10, 20, &a, &b);
    assert!(c
        .iter()
        .zip(&want)
        .all(|(g, w)| (g - (w + 3.0)).abs() < 1e-4));
}

#[test]
fn cgemm_multiplies_complex_matrices_with_scalars_by_pointer() {
    // [1+i, 2] · [[1], [i]] = [1+i + 2i] = [1+3i]; times α = 2, plus β = 1 times C = 1.
    let a = [c32::new(1.0, 1.0), c32::new(2.0, 0.0)];
    let b = [c32::new(1.0, 0.0), c32::new(0.0, 1.0)];
    let mut c = [c32::new(1.0, 0.0)];
    let (alpha, beta) = (c32::new(2.0, 0.0), c32::new(1.0, 0.0));
    unsafe {
        cblas_cgemm(
            ROW_MAJOR,
            NO_TRANS,
            NO_TRANS,
            1,
            1,
            2,
            &alpha,
            a.as_ptr(),
            2,
            b.as_ptr(),
            1,
            &beta,
            c.as_mut_ptr(),
            1,
        )
    };
    assert_eq!(c[0], c32::new(3.0, 6.0));
}
