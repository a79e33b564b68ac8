//! Passes over fixed chunks of unknowns, run on rayon's pool or in order.
//!
//! Every pass writes only inside each chunk's own range; partial sums are
//! returned per chunk and added in chunk order, so results are bit-identical
//! whether the chunks run in parallel or one after the other.

use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;

use crate::stencil::Chunk;

/// A vector shared by the chunks of one pass. Each pass promises, where it
/// uses it, that the index sets written by different chunks are disjoint.
/// [`Raw::get`] and [`Raw::set`] are relaxed atomic accesses (plain moves on
/// x86-64 and aarch64), so a read of an entry another chunk writes in the same
/// pass is not a data race; the passes only do that for values they multiply
/// by a zero coupling (a segment's guard neighbours), so results do not
/// depend on it.
#[derive(Clone, Copy)]
pub(crate) struct Raw {
    ptr: *mut f64,
    len: usize,
}

// `Raw::atomic` views an f64 as an AtomicU64 (not so on i686, where f64 is
// 4-aligned).
const _: () = assert!(
    std::mem::align_of::<f64>() == std::mem::align_of::<AtomicU64>()
        && std::mem::size_of::<f64>() == std::mem::size_of::<AtomicU64>()
);

// SAFETY: access follows the per-pass discipline documented on the type.
unsafe impl Send for Raw {}
// SAFETY: as above.
unsafe impl Sync for Raw {}

impl Raw {
    pub fn new(v: &mut [f64]) -> Self {
        Self {
            ptr: v.as_mut_ptr(),
            len: v.len(),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// # Safety
    /// `i < len`.
    #[inline(always)]
    unsafe fn atomic(&self, i: usize) -> &AtomicU64 {
        debug_assert!(i < self.len);
        // SAFETY: in bounds (the caller's promise); f64 and AtomicU64 have the
        // same size and alignment (asserted at compile time below).
        unsafe { &*(self.ptr.add(i) as *const AtomicU64) }
    }

    /// Element `i` (relaxed atomic load).
    ///
    /// # Safety
    /// `i < len`, and no slice from [`Raw::range`] or [`Raw::all`] covering
    /// `i` is alive.
    #[inline(always)]
    pub unsafe fn get(&self, i: usize) -> f64 {
        // SAFETY: the caller's promise.
        f64::from_bits(unsafe { self.atomic(i) }.load(Ordering::Relaxed))
    }

    /// Sets element `i` (relaxed atomic store).
    ///
    /// # Safety
    /// `i < len`, no slice from [`Raw::range`] or [`Raw::all`] covering `i`
    /// is alive, and no other chunk writes `i` during the pass.
    #[inline(always)]
    pub unsafe fn set(&self, i: usize, v: f64) {
        // SAFETY: the caller's promise.
        unsafe { self.atomic(i) }.store(v.to_bits(), Ordering::Relaxed)
    }

    /// The whole vector, read-only.
    ///
    /// # Safety
    /// No chunk writes the vector while the slice lives.
    pub unsafe fn all(&self) -> &[f64] {
        // SAFETY: the caller's promise.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }

    /// Elements `a..b` as a slice.
    ///
    /// # Safety
    /// `a <= b <= len`, and no other chunk reads or writes `a..b` while the
    /// slice lives.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn range(&self, a: usize, b: usize) -> &mut [f64] {
        assert!(a <= b && b <= self.len);
        // SAFETY: in bounds (asserted); exclusivity is the caller's promise.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(a), b - a) }
    }
}

/// Runs `f` on every chunk (in parallel when `parallel`).
pub(crate) fn each(chunks: &[Chunk], parallel: bool, f: impl Fn(&Chunk) + Sync + Send) {
    if parallel {
        chunks.par_iter().for_each(f);
    } else {
        chunks.iter().for_each(f);
    }
}

/// Runs `f` on every chunk and adds the results in chunk order.
pub(crate) fn sum(
    chunks: &[Chunk],
    parallel: bool,
    f: impl Fn(&Chunk) -> f64 + Sync + Send,
) -> f64 {
    if parallel {
        let parts: Vec<f64> = chunks.par_iter().map(f).collect();
        parts.iter().sum()
    } else {
        chunks.iter().map(f).sum()
    }
}
