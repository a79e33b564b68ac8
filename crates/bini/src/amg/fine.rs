//! The fine level's red-black Gauss-Seidel on the matrix-free stencil, over
//! the fixed chunks of [`crate::par`].

use crate::par::{self, Raw};
use crate::problem::Segment;
use crate::stencil::{Chunk, Stencil};

/// Runs `f` on every red unknown ((col + row) % 2 == 0), chunk by chunk.
pub(super) fn each_red(
    chunks: &[Chunk],
    parallel: bool,
    segs: &[Segment],
    colour: &[u8],
    f: impl Fn(usize) + Sync + Send,
) {
    par::each(chunks, parallel, |c| {
        for (s, &c0) in segs[c.segments.0..c.segments.1]
            .iter()
            .zip(&colour[c.segments.0..c.segments.1])
        {
            let first = usize::from(c0 != 0);
            for i in (s.start as usize + first..s.end as usize).step_by(2) {
                f(i);
            }
        }
    });
}

/// One half-sweep of red-black Gauss-Seidel on the fine stencil: every
/// unknown of colour `c` ((col + row) % 2) is solved for from its neighbours,
/// which all have the other colour (so the chunks are independent).
#[allow(clippy::too_many_arguments)]
pub(super) fn half_sweep(
    chunks: &[Chunk],
    parallel: bool,
    segs: &[Segment],
    colour: &[u8],
    c: u8,
    a: &Stencil,
    inv_diag: &[f64],
    b: &[f64],
    x: Raw,
) {
    par::each(chunks, parallel, |ch| {
        for (s, &c0) in segs[ch.segments.0..ch.segments.1]
            .iter()
            .zip(&colour[ch.segments.0..ch.segments.1])
        {
            let first = usize::from(c0 != c);
            match (s.up_offset, s.down_offset) {
                (0, 0) => gs_run::<false, false>(s, first, a, inv_diag, b, x),
                (_, 0) => gs_run::<true, false>(s, first, a, inv_diag, b, x),
                (0, _) => gs_run::<false, true>(s, first, a, inv_diag, b, x),
                _ => gs_run::<true, true>(s, first, a, inv_diag, b, x),
            }
        }
    });
}

/// The residual `b - A x` of every red unknown of `segs`, into `res`
/// (read-only `x` during the pass; each chunk writes its own red entries).
pub(super) fn red_residual(
    segs: &[Segment],
    colour: &[u8],
    a: &Stencil,
    b: &[f64],
    x: Raw,
    res: Raw,
) {
    for (s, &c0) in segs.iter().zip(colour) {
        let first = usize::from(c0 != 0);
        let (ou, od) = (s.up_offset as usize, s.down_offset as usize);
        let (lo, hi) = (s.start as usize, s.end as usize);
        assert!(lo >= 1 && hi < x.len() && hi - 1 + od < x.len() && lo >= ou);
        assert!(hi <= a.diag.len() && hi <= b.len() && hi <= res.len());
        for i in (lo + first..hi).step_by(2) {
            // SAFETY: indices in bounds (asserted); x is not written during
            // this pass and res[i] belongs to this chunk.
            unsafe {
                let mut v = b[i]
                    - a.diag[i] * x.get(i)
                    - a.right[i] * x.get(i + 1)
                    - a.right[i - 1] * x.get(i - 1);
                if od != 0 {
                    v -= a.down[i] * x.get(i + od);
                }
                if ou != 0 {
                    v -= a.down[i - ou] * x.get(i - ou);
                }
                res.set(i, v);
            }
        }
    }
}

#[inline(always)]
fn gs_run<const UP: bool, const DOWN: bool>(
    s: &Segment,
    first: usize,
    a: &Stencil,
    inv_diag: &[f64],
    b: &[f64],
    x: Raw,
) {
    let (lo, hi) = (s.start as usize, s.end as usize);
    let (ou, od) = (s.up_offset as usize, s.down_offset as usize);
    // Bounds checked once per segment; the loop below stays in range.
    assert!(lo >= 1 && hi < x.len() && (!DOWN || hi - 1 + od < x.len()) && (!UP || lo >= ou));
    assert!(hi <= a.diag.len() && hi <= inv_diag.len() && hi <= b.len());
    assert!(a.right.len() == a.diag.len() && a.down.len() == a.diag.len());
    for i in (lo + first..hi).step_by(2) {
        // SAFETY: lo - 1 ..= hi and the offset neighbours are in bounds
        // (asserted). In a half-sweep only this chunk writes i. The
        // neighbours read have the other colour, except the guards lo - 1 and
        // hi at a segment's ends, which may have this colour and lie in
        // another chunk: `Raw` reads them atomically, and their couplings are
        // zero.
        unsafe {
            let mut v = *b.get_unchecked(i)
                - *a.right.get_unchecked(i) * x.get(i + 1)
                - *a.right.get_unchecked(i - 1) * x.get(i - 1);
            if DOWN {
                v -= *a.down.get_unchecked(i) * x.get(i + od);
            }
            if UP {
                v -= *a.down.get_unchecked(i - ou) * x.get(i - ou);
            }
            x.set(i, v * *inv_diag.get_unchecked(i));
        }
    }
}
