//! The shared parallel and SIMD machinery of the per-pixel stages: bands of rows on the rayon pool
//! (`for_row_bands`, [`PARALLEL_BAND_PX`]) and the runtime CPU dispatch of the hot kernels
//! (`simd_kernel!`, one target list for every kernel of the crate).

use rayon::prelude::*;

/// Pixels per parallel band of the per-pixel stages (a multiple of their 64-pixel blocks): frames of
/// at least two bands (about 640x200 and up) are split over the rayon pool.
pub const PARALLEL_BAND_PX: usize = 64 * 1024;

/// Marks a hot kernel for runtime CPU dispatch (AVX-512, AVX2, else the plain x86-64 build): the
/// one target list of every SIMD kernel of the crate (difference, background update, smoothing,
/// cleaning, components, threshold, illumination-change suppression).
macro_rules! simd_kernel {
    ($(#[$m:meta])* $vis:vis fn $($rest:tt)*) => {
        $(#[$m])*
        #[multiversion::multiversion(targets(
            "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma+bmi1+bmi2+lzcnt+popcnt",
            "x86_64+avx2+fma+bmi1+bmi2+lzcnt+popcnt"
        ))]
        $vis fn $($rest)*
    };
}
pub(crate) use simd_kernel;

/// Runs `kernel(y0, band)` over bands of whole rows of `dst` (row `y0` first): bands of about
/// [`PARALLEL_BAND_PX`] pixels on the rayon pool for large images, one band otherwise. Kernels
/// compute each output row from the source alone, so the result is the same for any split and any
/// thread count.
pub(crate) fn for_row_bands<T: Send>(
    dst: &mut [T],
    w: usize,
    kernel: impl Fn(usize, &mut [T]) + Sync,
) {
    let band_px = PARALLEL_BAND_PX;
    if dst.len() >= 2 * band_px {
        let rows = (band_px / w).max(1);
        dst.par_chunks_mut(rows * w)
            .enumerate()
            .for_each(|(i, band)| kernel(i * rows, band));
    } else {
        kernel(0, dst);
    }
}
