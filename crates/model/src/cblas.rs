//! The CBLAS entry points that ndarray's `blas` feature calls (`cblas_sgemm` and friends),
//! computed by `gemm`, the crate whose kernels the flex backend multiplies with. With the
//! `gemm-blas` feature, every ndarray matrix product with a side over 7 (ndarray's cut-off)
//! runs on gemm's packed SIMD kernels instead of `matrixmultiply`'s.
//!
//! **Batch invariance.** A run's numbers must not depend on which episodes share a batch
//! (`language::tests::an_encoding_does_not_depend_on_the_instructions_prefilled_with_it` in
//! `me-train`), so each row of `C` must come out of the same arithmetic whatever the number of
//! rows `m`. gemm picks its path partly by `m`, and [`rows_invariant`] steers every call onto one:
//! - `m = 1` takes a matrix-vector path: a single row is computed padded to two rows;
//! - `m · n ≤ 256` with `A` row-major and `B` column-major takes a dot-product ("horizontal")
//!   kernel: `B` is then copied row-major, which leaves only the packed kernel;
//! - `k > 512` blocks the depth by 512 when `m, n ≤ 64` and by a cache-derived size otherwise:
//!   with `n ≤ 64` rows go in chunks of at most 64;
//! - `n = 1` or `k ≤ 2` are plain loops (they would also switch path with `m`).
//!
//! Complex products are passed straight to gemm (burn never makes them).

use gemm::{c32, c64, gemm, Parallelism};
use std::os::raw::c_int;

const COL_MAJOR: c_int = 102;
const NO_TRANS: c_int = 111;
const CONJ_TRANS: c_int = 113;

/// A strided matrix: element `(i, j)` at `ptr[i·rs + j·cs]`.
#[derive(Clone, Copy)]
struct View<T> {
    ptr: *const T,
    rs: isize,
    cs: isize,
}

/// `op(X)` of a CBLAS operand stored in `layout` with leading dimension `ld`.
fn operand<T>(ptr: *const T, layout: c_int, trans: c_int, ld: c_int) -> View<T> {
    let ld = ld as isize;
    let (rs, cs) = if layout == COL_MAJOR {
        (1, ld)
    } else {
        (ld, 1)
    };
    let (rs, cs) = if trans == NO_TRANS {
        (rs, cs)
    } else {
        (cs, rs)
    };
    View { ptr, rs, cs }
}

/// A strided destination: element `(i, j)` at `ptr[i·rs + j·cs]`.
#[derive(Clone, Copy)]
struct Dst<T> {
    ptr: *mut T,
    rs: isize,
    cs: isize,
}

/// The destination `C` stored in `layout` with leading dimension `ld`.
fn destination<T>(ptr: *mut T, layout: c_int, ld: c_int) -> Dst<T> {
    let View { rs, cs, .. } = operand(ptr as *const T, layout, NO_TRANS, ld);
    Dst { ptr, rs, cs }
}

/// One product `C ← α·A·B + β·C` with `A: [m, k]`, `B: [k, n]`, `C: [m, n]`.
#[derive(Clone, Copy)]
struct Product<T> {
    m: usize,
    n: usize,
    k: usize,
    alpha: T,
    a: View<T>,
    b: View<T>,
    beta: T,
    c: Dst<T>,
}

impl<T: Copy + Default + PartialEq> Product<T> {
    /// BLAS: with β = 0, C is not read (it may hold anything, NaN included).
    fn reads_c(&self) -> bool {
        self.beta != T::default()
    }

    /// Rows `from..from + rows` of the product.
    ///
    /// # Safety
    /// The rows must lie inside `A` and `C`.
    unsafe fn rows(self, from: usize, rows: usize) -> Self {
        let a = View {
            ptr: self.a.ptr.offset(from as isize * self.a.rs),
            ..self.a
        };
        let c = Dst {
            ptr: self.c.ptr.offset(from as isize * self.c.rs),
            ..self.c
        };
        Product {
            m: rows,
            a,
            c,
            ..self
        }
    }
}

/// As flex: gemm's own threads only for products of at least 192³ multiply-adds.
fn parallelism(m: usize, n: usize, k: usize) -> Parallelism {
    if m * n * k >= 192 * 192 * 192 {
        Parallelism::Rayon(0)
    } else {
        Parallelism::None
    }
}

/// The real scalars ndarray multiplies through BLAS.
trait Real:
    Copy + Default + PartialEq + std::ops::Add<Output = Self> + std::ops::Mul<Output = Self> + 'static
{
}
impl Real for f32 {}
impl Real for f64 {}

/// One gemm call, conjugating `A` and `B` as asked.
///
/// # Safety
/// The views must address `m × k`, `k × n` and `m × n` valid elements, `C` not aliasing `A`/`B`.
unsafe fn call<T: 'static + Copy + Default + PartialEq>(p: Product<T>, conj: (bool, bool)) {
    let (a, b, c) = (p.a, p.b, p.c);
    // gemm computes dst ← alpha·dst + beta·lhs·rhs: its alpha is BLAS's beta.
    gemm(
        p.m,
        p.n,
        p.k,
        c.ptr,
        c.cs,
        c.rs,
        p.reads_c(),
        a.ptr,
        a.cs,
        a.rs,
        b.ptr,
        b.cs,
        b.rs,
        p.beta,
        p.alpha,
        false,
        conj.0,
        conj.1,
        parallelism(p.m, p.n, p.k),
    );
}

/// The product with every row of `C` computed as it would be alone (module docs).
///
/// # Safety
/// As [`call`].
unsafe fn rows_invariant<T: Real>(p: Product<T>) {
    if p.m == 0 || p.n == 0 {
        return;
    }
    if p.n == 1 || p.k <= 2 {
        return plain(p);
    }
    let chunk = if p.k > 512 && p.n <= 64 { 64 } else { p.m };
    let mut row = 0;
    while row < p.m {
        let rows = chunk.min(p.m - row);
        chunk_rows(p.rows(row, rows));
        row += rows;
    }
}

/// One chunk of [`rows_invariant`]: pads a single row to two, and copies a column-major `B`
/// that would take the horizontal kernel.
///
/// # Safety
/// As [`call`].
unsafe fn chunk_rows<T: Real>(p: Product<T>) {
    let (n, k) = (p.n, p.k);
    // One row: a two-row problem whose second row is zero, on row-major copies.
    let a2: Vec<T>;
    let mut c2 = Vec::new();
    let mut q = p;
    if p.m == 1 {
        a2 = (0..2 * k)
            .map(|j| match j < k {
                true => *p.a.ptr.offset(j as isize * p.a.cs),
                false => T::default(),
            })
            .collect();
        c2 = vec![T::default(); 2 * n];
        if p.reads_c() {
            for (j, v) in c2[..n].iter_mut().enumerate() {
                *v = *p.c.ptr.offset(j as isize * p.c.cs);
            }
        }
        q.m = 2;
        q.a = View {
            ptr: a2.as_ptr(),
            rs: k as isize,
            cs: 1,
        };
        q.c = Dst {
            ptr: c2.as_mut_ptr(),
            rs: n as isize,
            cs: 1,
        };
    }
    let b_row_major: Vec<T>;
    if q.a.cs == 1 && q.b.rs == 1 && q.m * n <= 256 {
        let b = q.b;
        b_row_major = (0..k * n)
            .map(|e| {
                *b.ptr
                    .offset((e / n) as isize * b.rs + (e % n) as isize * b.cs)
            })
            .collect();
        q.b = View {
            ptr: b_row_major.as_ptr(),
            rs: n as isize,
            cs: 1,
        };
    }
    call(q, (false, false));
    if p.m == 1 {
        for (j, v) in c2[..n].iter().enumerate() {
            *p.c.ptr.offset(j as isize * p.c.cs) = *v;
        }
    }
}

/// The plain triple loop, summing over the depth in order.
///
/// # Safety
/// As [`call`].
unsafe fn plain<T: Real>(p: Product<T>) {
    let (a, b, c) = (p.a, p.b, p.c);
    for i in 0..p.m as isize {
        for j in 0..p.n as isize {
            let mut sum = T::default();
            for d in 0..p.k as isize {
                sum = sum + *a.ptr.offset(i * a.rs + d * a.cs) * *b.ptr.offset(d * b.rs + j * b.cs);
            }
            let dst = c.ptr.offset(i * c.rs + j * c.cs);
            *dst = match p.reads_c() {
                true => p.alpha * sum + p.beta * *dst,
                false => p.alpha * sum,
            };
        }
    }
}

/// Element 0 of a BLAS vector of `n` elements with increment `inc`: a negative increment walks
/// from the end of the memory it addresses.
///
/// # Safety
/// `x` must address the vector's elements.
unsafe fn first<T>(x: *const T, n: c_int, inc: c_int) -> *const T {
    if inc >= 0 {
        x
    } else {
        // wrapping: an empty vector (n = 0) is never read.
        x.wrapping_offset(((n - 1) * -inc) as isize)
    }
}

/// A BLAS vector as a one-column matrix.
///
/// # Safety
/// As [`first`].
unsafe fn column<T>(x: *const T, n: c_int, inc: c_int) -> View<T> {
    View {
        ptr: first(x, n, inc),
        rs: inc as isize,
        cs: 0,
    }
}

/// Defines a CBLAS `?gemm` symbol: `C ← α·op(A)·op(B) + β·C`, with the scalars passed as
/// `$scalar` and read into `$t` by `$read`, computed by `$run(product, (conj A, conj B))`.
macro_rules! gemm_symbol {
    ($name:ident, $t:ty, $scalar:ty, $read:expr, $run:expr) => {
        /// A CBLAS `?gemm` entry point (module docs).
        ///
        /// # Safety
        /// CBLAS's contract: the pointers address matrices of the given shapes and strides.
        #[no_mangle]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $name(
            layout: c_int,
            trans_a: c_int,
            trans_b: c_int,
            m: c_int,
            n: c_int,
            k: c_int,
            alpha: $scalar,
            a: *const $t,
            lda: c_int,
            b: *const $t,
            ldb: c_int,
            beta: $scalar,
            c: *mut $t,
            ldc: c_int,
        ) {
            let product = Product {
                m: m as usize,
                n: n as usize,
                k: k as usize,
                alpha: $read(alpha),
                a: operand(a, layout, trans_a, lda),
                b: operand(b, layout, trans_b, ldb),
                beta: $read(beta),
                c: destination(c, layout, ldc),
            };
            $run(product, (trans_a == CONJ_TRANS, trans_b == CONJ_TRANS));
        }
    };
}

/// Real products: [`rows_invariant`] (real matrices have nothing to conjugate).
unsafe fn real<T: Real>(p: Product<T>, _conj: (bool, bool)) {
    rows_invariant(p)
}

gemm_symbol!(cblas_sgemm, f32, f32, |x| x, real);
gemm_symbol!(cblas_dgemm, f64, f64, |x| x, real);
gemm_symbol!(cblas_cgemm, c32, *const c32, |x: *const c32| *x, call);
gemm_symbol!(cblas_zgemm, c64, *const c64, |x: *const c64| *x, call);

macro_rules! vector_symbols {
    ($t:ty, $gemv:ident, $dot:ident) => {
        /// CBLAS `?gemv`: `y ← α·op(A)·x + β·y`, summed in order.
        ///
        /// # Safety
        /// CBLAS's contract.
        #[no_mangle]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $gemv(
            layout: c_int,
            trans: c_int,
            m: c_int,
            n: c_int,
            alpha: $t,
            a: *const $t,
            lda: c_int,
            x: *const $t,
            incx: c_int,
            beta: $t,
            y: *mut $t,
            incy: c_int,
        ) {
            let (rows, cols) = if trans == NO_TRANS { (m, n) } else { (n, m) };
            let y = column(y, rows, incy);
            plain(Product {
                m: rows as usize,
                n: 1,
                k: cols as usize,
                alpha,
                a: operand(a, layout, trans, lda),
                b: column(x, cols, incx),
                beta,
                c: Dst {
                    ptr: y.ptr as *mut $t,
                    rs: y.rs,
                    cs: 0,
                },
            });
        }

        /// CBLAS `?dot`, summed in order.
        ///
        /// # Safety
        /// CBLAS's contract.
        #[no_mangle]
        pub unsafe extern "C" fn $dot(
            n: c_int,
            x: *const $t,
            incx: c_int,
            y: *const $t,
            incy: c_int,
        ) -> $t {
            let (x, y) = (column(x, n, incx), column(y, n, incy));
            (0..n as isize)
                .map(|i| *x.ptr.offset(i * x.rs) * *y.ptr.offset(i * y.rs))
                .sum()
        }
    };
}

vector_symbols!(f32, cblas_sgemv, cblas_sdot);
vector_symbols!(f64, cblas_dgemv, cblas_ddot);

#[cfg(test)]
#[path = "cblas_tests.rs"]
mod tests;
