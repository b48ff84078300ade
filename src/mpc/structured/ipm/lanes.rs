//! The memory layout of the per-cone tails and the helpers every pass uses on it.
//!
//! A cone's tail (`H` values) is stored in tiles: `LANES` adjacent cones form a tile whose
//! `H` rows of `LANES` values are stored back to back ([`tail_base`], [`rows`]), so a pass reads
//! contiguous memory and every per-cone operation is a loop over a row's lanes. [`tiles!`]
//! walks a range of cones in full tiles, then one cone at a time; [`get_lanes`], [`set_lanes`],
//! [`tile`] move a tile's lanes in and out of registers; [`add_lanes`], [`fold_lanes`]
//! accumulate per-row sums lane-wise. [`vvt_batch`] sums the Schur complement's `V Vᵀ` over a
//! batch of tiles, and [`row_loop_barrier`] keeps the compiler vectorising across a row's lanes
//! rather than across rows.
//!
//! Everything here is `#[inline(always)]`: these are the inner loops of the passes and must be
//! compiled inside the `target_feature` entry points of `isa`.

/// Cones per register tile: one AVX-512 vector of f64 (two AVX2, four SSE2 vectors). Measured: 8 lanes
/// beat 4 (177M against 214M instructions for four K = 380 solves), the per-row slicing of
/// a tile being amortised over more cones.
pub(super) const LANES: usize = 8;

/// Runs `$body` for the cones of `$range` in tiles: with `$l` a constant `LANES` while a full,
/// aligned tile fits, then with `$l = 1` for the remaining cones. `$c0` is the tile's first
/// cone.
macro_rules! tiles {
    ($range:expr, |$c0:ident, $l:ident| $body:block) => {{
        let range: std::ops::Range<usize> = $range;
        let mut $c0 = range.start;
        {
            const $l: usize = LANES;
            while $c0 % LANES == 0 && $c0 + $l <= range.end {
                $body
                $c0 += $l;
            }
        }
        {
            const $l: usize = 1;
            while $c0 < range.end {
                $body
                $c0 += $l;
            }
        }
    }};
}
pub(super) use tiles;

/// The two parts of the cones with the H-vector their map gives for `x`: the scenario cones
/// (`0..n_g`, map `G`: `gx = G x`) and the identity-map cones (`n_g..nc`: `x` itself). The
/// flag says which part it is.
#[inline(always)]
pub(super) fn parts<'m>(
    n_g: usize,
    nc: usize,
    gx: &'m [f64],
    x: &'m [f64],
) -> [(std::ops::Range<usize>, &'m [f64], bool); 2] {
    [(0..n_g, gx, true), (n_g..nc, x, false)]
}

/// Length of a tail matrix in the tiled layout: `⌈nc/LANES⌉` tiles of `H × LANES` values.
pub(super) fn tail_len(h: usize, nc: usize) -> usize {
    nc.div_ceil(LANES) * LANES * h
}

/// Offset of element (row 0, cone c) of a tail matrix. Tiles of `LANES` adjacent cones are
/// stored one after the other, each row-major (`H` rows of `LANES` values), so a tile's
/// passes read contiguous memory; element (i, c) is at `tail_base(c, h) + i·LANES`.
#[inline(always)]
pub(super) fn tail_base(c: usize, h: usize) -> usize {
    (c / LANES) * LANES * h + c % LANES
}

/// The `H` rows of the tile holding cone `c0`, each `LANES` values.
#[inline(always)]
pub(super) fn rows(x: &[f64], c0: usize, h: usize) -> &[[f64; LANES]] {
    let start = (c0 / LANES) * LANES * h;
    x[start..start + LANES * h].as_chunks::<LANES>().0
}

/// Mutable [`rows`].
#[inline(always)]
pub(super) fn rows_mut(x: &mut [f64], c0: usize, h: usize) -> &mut [[f64; LANES]] {
    let start = (c0 / LANES) * LANES * h;
    x[start..start + LANES * h].as_chunks_mut::<LANES>().0
}

/// The `L` lanes of a tile row that belong to the cones `c0..c0 + L`.
#[inline(always)]
pub(super) fn get_lanes<const L: usize>(row: &[f64; LANES], c0: usize) -> [f64; L] {
    let o = if L == LANES { 0 } else { c0 % LANES };
    row[o..o + L].try_into().expect("lanes inside a tile row")
}

/// Writes the `L` lanes of cones `c0..c0 + L` into a tile row.
#[inline(always)]
pub(super) fn set_lanes<const L: usize>(row: &mut [f64; LANES], c0: usize, x: [f64; L]) {
    let o = if L == LANES { 0 } else { c0 % LANES };
    row[o..o + L].copy_from_slice(&x);
}

/// The values of a per-cone array for cones `c0..c0 + L`.
#[inline(always)]
pub(super) fn tile<const L: usize>(x: &[f64], c0: usize) -> [f64; L] {
    x[c0..c0 + L]
        .try_into()
        .expect("tile inside the cone array")
}

/// Adds `x` into the first `L` lane accumulators.
#[inline(always)]
pub(super) fn add_lanes<const L: usize>(acc: &mut [f64; LANES], x: [f64; L]) {
    for l in 0..L {
        acc[l] += x[l];
    }
}

/// Sums each row's lane accumulators into `out` and clears them.
#[inline(always)]
pub(super) fn fold_lanes(acc: &mut [[f64; LANES]], out: &mut [f64]) {
    for (o, a) in out.iter_mut().zip(acc.iter_mut()) {
        *o = a.iter().sum();
        *a = [0.0; LANES];
    }
}

/// Full tiles per batch of the top pass's V Vᵀ. 8 tiles of H = 24 rows are 12 KiB of f·v₁, well
/// inside L1.
pub(super) const VVT_BATCH: usize = 8;

/// Adds `Σ_t X_t X_tᵀ` into the lane sums `schur` (H × H, lower triangle) for the `tiles`
/// full tiles `X_t` (H rows of `LANES` cones each) at the start of `x`.
///
/// Why a batch: summed tile by tile, every entry's lane sums are loaded and stored once per
/// tile, two stores per two multiply-adds, and the sweep was bound by the stores (the
/// largest single cost of a K = 380 solve, 15 % in `perf`). Here, blocks of four entries of a
/// row keep their lane sums in registers over the whole batch and are stored once.
#[inline(always)]
pub(super) fn vvt_batch(x: &[[f64; LANES]], tiles: usize, h: usize, schur: &mut [[f64; LANES]]) {
    const JB: usize = 4;
    let x = &x[..tiles * h];
    let schur = &mut schur[..h * h];
    for i in 0..h {
        let mut j0 = 0;
        while j0 <= i {
            // Columns j0..j0 + JB, clamped to the last row (the extra ones are dropped).
            let js: [usize; JB] = std::array::from_fn(|q| (j0 + q).min(h - 1));
            let mut acc = [[0.0f64; LANES]; JB];
            for xt in x.chunks_exact(h) {
                row_loop_barrier();
                let xi = xt[i];
                for q in 0..JB {
                    let xj = xt[js[q]];
                    for l in 0..LANES {
                        acc[q][l] += xi[l] * xj[l];
                    }
                }
            }
            for (q, accq) in acc.iter().enumerate() {
                if j0 + q <= i {
                    let e = &mut schur[i * h + j0 + q];
                    for l in 0..LANES {
                        e[l] += accq[l];
                    }
                }
            }
            j0 += JB;
        }
    }
}

/// Marks the body of a loop over a tile's rows. LLVM's loop vectoriser otherwise vectorises
/// that loop across rows, with gathers of stride `LANES` (measured in the generated code,
/// `vgatherqpd`), instead of the lanes within each row (the SLP vectoriser's job once the
/// row loop stays scalar). An empty `asm!` with side effects is a call the loop vectoriser
/// cannot widen; it emits no instruction and, with `nomem`, lets every value stay in
/// registers.
#[inline(always)]
pub(super) fn row_loop_barrier() {
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    // SAFETY: an empty assembly block: no instruction, no memory, stack or flags touched.
    unsafe {
        std::arch::asm!("", options(nomem, nostack, preserves_flags));
    }
}
