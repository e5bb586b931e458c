//! The ndarray backend's matrix multiply, chosen at build time:
//! - `gemm-blas` (the default of the `meta-explore` package): ndarray's BLAS path served by
//!   `gemm`, flex's kernels, in [`crate::cblas`], batch-invariant;
//! - `openblas`: OpenBLAS's sgemm (Debian's `libopenblas-dev`; `cargo build --release
//!   --features openblas`), which wins over `gemm-blas`;
//! - neither: ndarray's own `matrixmultiply`.
//!
//! The flex backend never uses BLAS.
//!
//! Why OpenBLAS is not the default: it picks its kernels and blocking by matrix size, so an
//! instruction encoded alone and inside a batch of five differ in the last bits, which
//! `language::tests::an_encoding_does_not_depend_on_the_instructions_prefilled_with_it` (in
//! `me-train`) forbids: with it, a run's numbers depend on which episodes share a batch. Use it
//! for speed where bit-for-bit repeatability across batch compositions does not matter.
//!
//! Our parallelism is data-parallel workers, one per core, so OpenBLAS's own threads would
//! oversubscribe the cores: measured on 2 cores (README, "Measured"), ndarray with two workers
//! ran 247 navigation steps/s with OpenBLAS's default threads, about what it runs without
//! OpenBLAS, and 20–30% more than without it with one thread per worker. [`configure`]
//! therefore pins it to one thread unless `OPENBLAS_NUM_THREADS` says otherwise.

/// What multiplies ndarray's matrices in this build, for reports.
pub fn matmul_backend() -> String {
    #[cfg(feature = "openblas")]
    {
        // SAFETY: a plain getter of OpenBLAS's global thread count.
        let n = unsafe { openblas_get_num_threads() };
        format!("OpenBLAS sgemm, {n} thread(s)")
    }
    #[cfg(all(feature = "gemm-blas", not(feature = "openblas")))]
    {
        "gemm (flex's kernels) through ndarray's BLAS path".to_string()
    }
    #[cfg(not(any(feature = "gemm-blas", feature = "openblas")))]
    {
        "ndarray's matrixmultiply".to_string()
    }
}

/// One OpenBLAS thread per worker unless `OPENBLAS_NUM_THREADS` is set; nothing without the
/// `openblas` feature. Call it once, before any work.
pub fn configure() {
    #[cfg(feature = "openblas")]
    if std::env::var_os("OPENBLAS_NUM_THREADS").is_none() {
        // SAFETY: sets OpenBLAS's global thread count before any BLAS call runs.
        unsafe { openblas_set_num_threads(1) };
    }
}

#[cfg(feature = "openblas")]
extern "C" {
    fn openblas_set_num_threads(n: std::os::raw::c_int);
    fn openblas_get_num_threads() -> std::os::raw::c_int;
}
