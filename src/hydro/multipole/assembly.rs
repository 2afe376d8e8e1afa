//! Assembly of the multipole friction system: one lab-frame block per sphere pair
//! (pair-frame propagator from [`Tables`], rotated with the real-harmonic rotation
//! matrices, so a pair costs `O(L^3)` for the propagator and the rotation of its sparse
//! pair-frame form), the constant single-sphere blocks on the diagonal, computed in
//! parallel over the caller's rayon pool. Each matrix entry is written by exactly one task,
//! so the result does not depend on the number of threads.
//!
//! Global ordering of the unknowns (`N` spheres, `nb = 3 L (L + 2)` per sphere): first the
//! `nb - 6` higher multipoles of every sphere (sphere-major), then the force and torque
//! of every sphere `(Fx, Fy, Fz, Tx, Ty, Tz)` sphere-major. With this ordering the trailing
//! `6N x 6N` block of the Cholesky factor gives the mobility directly (Schur complement).

use super::rotation::{pair_frame, wigner_real};
use super::translation::{GroupKind, Tables};
use faer::Mat;
use rayon::prelude::*;

/// Scratch for one pair block (reused across pairs on one thread).
#[derive(Debug, Default)]
pub struct PairWs {
    d: Vec<Vec<f64>>,
    b: Vec<f64>,
    e: Vec<f64>,
    /// The lab-frame block, row-major `nb x nb`.
    pub out: Vec<f64>,
}

/// Global index of basis function `alpha` of sphere `p` among `n` spheres.
#[inline]
pub fn global_index(nb: usize, n: usize, p: usize, alpha: usize) -> usize {
    let nx = nb - 6;
    if alpha < 6 { nx * n + 6 * p + alpha } else { p * nx + alpha - 6 }
}

/// Lab-frame block `A^{pq}` (row-major `nb x nb` into `ws.out`) for `rv = X_p - X_q`
/// (units of `d`, `|rv| >= 1`): `A^{pq}_{ab} = <phi_a^p, G phi_b^q>`, velocity per force
/// in `v_b / mg` in the basis normalisation of [`Tables`].
pub fn lab_block(t: &Tables, rv: [f64; 3], ws: &mut PairWs) {
    // The crate is built for the baseline x86-64 target (SSE2); the kernel is compiled a
    // second and third time with wider vectors and picked at run time (same CPU, same
    // code path for every pair: results do not depend on the thread count).
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the enabled features (checked just above).
            return unsafe { lab_block_avx512(t, rv, ws) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { lab_block_avx2(t, rv, ws) };
        }
    }
    lab_block_impl(t, rv, ws)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn lab_block_avx512(t: &Tables, rv: [f64; 3], ws: &mut PairWs) {
    lab_block_impl(t, rv, ws)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lab_block_avx2(t: &Tables, rv: [f64; 3], ws: &mut PairWs) {
    lab_block_impl(t, rv, ws)
}

#[inline(always)]
fn lab_block_impl(t: &Tables, rv: [f64; 3], ws: &mut PairWs) {
    let rho = (rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]).sqrt();
    let e = [rv[0] / rho, rv[1] / rho, rv[2] / rho];
    let r = pair_frame(e);
    wigner_real(&r, t.order, &mut ws.d);
    t.propagator(rho, &mut ws.b);
    let nb = t.nb;
    ws.e.clear();
    ws.e.resize(nb * nb, 0.0);
    ws.out.resize(nb * nb, 0.0);
    let d = &ws.d;
    // Rotation slots: 0 the Cartesian matrix (row-major), l the D^l of degree l.
    let cart = [r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], r[2][0], r[2][1], r[2][2]];
    let mut slots: [&[f64]; 32] = [&[]; 32];
    slots[0] = &cart;
    for (l, dl) in d.iter().enumerate().skip(1) {
        slots[l] = dl;
    }
    // E = B D: entry (a, b) adds B_ab times row i' of b's group rotation to row a of E,
    // in entry order (rows ascending, then b ascending).
    for (&bv, &(off, slot, ip, len)) in ws.b.iter().zip(&t.entry_target) {
        let (off, ip, len) = (off as usize, ip as usize, len as usize);
        let drow = &slots[slot as usize][ip * len..(ip + 1) * len];
        let erow = &mut ws.e[off..off + len];
        for (o, dv) in erow.iter_mut().zip(drow) {
            *o += bv * dv;
        }
    }
    // A = D^T E, group by group of rows: row i of group g is sum_i' D_g[i'][i] E[i'],
    // summed over i' ascending (a kernel per group length, so the group's rows of E stay
    // in registers 8 columns at a time).
    for grp in &t.groups {
        let len = grp.len;
        let slot = match grp.kind {
            GroupKind::Cart => 0,
            GroupKind::Wigner(l) => l,
        };
        let dg = &slots[slot][..len * len];
        let e_rows = &ws.e[grp.start * nb..(grp.start + len) * nb];
        let out_rows = &mut ws.out[grp.start * nb..(grp.start + len) * nb];
        match len {
            3 => rotate_rows::<3>(dg, e_rows, out_rows, nb),
            5 => rotate_rows::<5>(dg, e_rows, out_rows, nb),
            7 => rotate_rows::<7>(dg, e_rows, out_rows, nb),
            9 => rotate_rows::<9>(dg, e_rows, out_rows, nb),
            11 => rotate_rows::<11>(dg, e_rows, out_rows, nb),
            13 => rotate_rows::<13>(dg, e_rows, out_rows, nb),
            15 => rotate_rows::<15>(dg, e_rows, out_rows, nb),
            17 => rotate_rows::<17>(dg, e_rows, out_rows, nb),
            19 => rotate_rows::<19>(dg, e_rows, out_rows, nb),
            21 => rotate_rows::<21>(dg, e_rows, out_rows, nb),
            _ => rotate_rows_any(dg, e_rows, out_rows, nb, len),
        }
    }
}

/// `out[i] = sum_{i'} dg[i' * N + i] e[i']` for the `N` rows (length `nb`) of one group,
/// summed over `i'` ascending.
#[inline(always)]
fn rotate_rows<const N: usize>(dg: &[f64], e: &[f64], out: &mut [f64], nb: usize) {
    let dg = &dg[..N * N];
    let full = nb / 8 * 8;
    let mut c0 = 0;
    while c0 < full {
        let mut ev = [[0.0f64; 8]; N];
        for (ip, row) in ev.iter_mut().enumerate() {
            row.copy_from_slice(&e[ip * nb + c0..ip * nb + c0 + 8]);
        }
        for i in 0..N {
            let mut acc = [0.0f64; 8];
            let w0 = dg[i];
            for k in 0..8 {
                acc[k] = w0 * ev[0][k];
            }
            for ip in 1..N {
                let w = dg[ip * N + i];
                for k in 0..8 {
                    acc[k] += w * ev[ip][k];
                }
            }
            out[i * nb + c0..i * nb + c0 + 8].copy_from_slice(&acc);
        }
        c0 += 8;
    }
    for c in full..nb {
        for i in 0..N {
            let mut acc = dg[i] * e[c];
            for ip in 1..N {
                acc += dg[ip * N + i] * e[ip * nb + c];
            }
            out[i * nb + c] = acc;
        }
    }
}

/// [`rotate_rows`] for a group length without a dedicated kernel.
fn rotate_rows_any(dg: &[f64], e: &[f64], out: &mut [f64], nb: usize, len: usize) {
    for c in 0..nb {
        for i in 0..len {
            let mut acc = dg[i] * e[c];
            for ip in 1..len {
                acc += dg[ip * len + i] * e[ip * nb + c];
            }
            out[i * nb + c] = acc;
        }
    }
}

#[derive(Clone, Copy)]
struct SyncPtr {
    ptr: *mut f64,
    cs: isize,
}
// SAFETY: the pointer is only used to write disjoint entries of one matrix that outlives
// the parallel region (see `assemble`).
unsafe impl Send for SyncPtr {}
unsafe impl Sync for SyncPtr {}

impl SyncPtr {
    /// Write entry `(i, j)`.
    ///
    /// # Safety
    /// `(i, j)` must be in bounds, and no other thread may access it concurrently.
    #[inline]
    unsafe fn write(self, i: usize, j: usize, v: f64) {
        unsafe { *self.ptr.offset(i as isize + j as isize * self.cs) = v };
    }
}

/// Fill the lower triangle of `a` (resized to `n nb x n nb`) with the Galerkin matrix of
/// the spheres at `x` (flat, units of `d`); the strict upper triangle is left unspecified.
/// `pairs` is scratch for the pair list.
pub fn assemble(t: &Tables, x: &[f64], a: &mut Mat<f64>, pairs: &mut Vec<(usize, usize)>) {
    let n = x.len() / 3;
    let nb = t.nb;
    let dim = n * nb;
    if a.nrows() != dim || a.ncols() != dim {
        *a = Mat::zeros(dim, dim);
    }
    pairs.clear();
    for p in 0..n {
        for q in p + 1..n {
            pairs.push((p, q));
        }
    }
    let am = a.as_mut();
    let sp = SyncPtr { ptr: am.as_ptr_mut(), cs: am.col_stride() };
    // Diagonal blocks.
    (0..n).into_par_iter().for_each(|p| {
        for al in 0..nb {
            let gi = global_index(nb, n, p, al);
            for be in 0..nb {
                let gj = global_index(nb, n, p, be);
                if gi >= gj {
                    // SAFETY: (gi, gj) lies in sphere p's diagonal block, written only here.
                    unsafe { sp.write(gi, gj, t.self_block[al * nb + be]) };
                }
            }
        }
    });
    // Pair blocks (p < q). In the global ordering, for p < q every entry between a
    // function of p and one of q lies in the lower triangle at (row in q, column in p),
    // except (force/torque of p, higher multipole of q), which lies at (row in p, column
    // in q). Loop so that the writes run down contiguous column segments.
    let nx = nb - 6;
    pairs.par_iter().for_each_init(PairWs::default, |ws, &(p, q)| {
        let rv = [x[3 * p] - x[3 * q], x[3 * p + 1] - x[3 * q + 1], x[3 * p + 2] - x[3 * q + 2]];
        lab_block(t, rv, ws);
        let blk = &ws.out;
        // SAFETY (all writes below): each unordered pair of global indices (one in p, one
        // in q) belongs to exactly one sphere pair, hence one task, and is written once at
        // its lower-triangle position; indices are in bounds by construction.
        for al in 0..nb {
            let col = global_index(nb, n, p, al);
            let row_blk = &blk[al * nb..(al + 1) * nb];
            // Rows: q's higher multipoles (contiguous), unless alpha is F/T of p.
            if al >= 6 {
                let r0 = q * nx;
                for (k, v) in row_blk[6..].iter().enumerate() {
                    unsafe { sp.write(r0 + k, col, *v) };
                }
            }
            // Rows: q's force/torque (contiguous).
            let r0 = nx * n + 6 * q;
            for (k, v) in row_blk[..6].iter().enumerate() {
                unsafe { sp.write(r0 + k, col, *v) };
            }
        }
        // (F/T of p) x (higher multipoles of q): row in p, column in q.
        for be in 6..nb {
            let col = q * nx + be - 6;
            let r0 = nx * n + 6 * p;
            for al in 0..6 {
                unsafe { sp.write(r0 + al, col, blk[al * nb + be]) };
            }
        }
    });
}
