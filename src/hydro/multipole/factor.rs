//! Dense Cholesky factorisation of the multipole system: faer's own in-place `L L^T`, or,
//! for systems of moderate size, a right-looking blocked driver with look-ahead built on
//! faer's kernels (its sequential Cholesky for diagonal blocks, its triangular solve and
//! its matrix product).
//!
//! # Why a driver of our own
//! On two threads faer's recursive factorisation spends part of its time in serial panel
//! steps. The look-ahead driver factors panel `k + 1` on one thread while the other starts
//! on the trailing update of panel `k` (work stealing then shares the update). Measured on
//! the 2-vCPU machine of `../shared/notes` in paired runs alternating the two on the same
//! matrix (40-60 pairs; the machine's speed drifts by up to 1.5x over minutes, so only
//! paired comparisons mean anything), `n = 1728` (N = 24 at L = 4): median 29.0-29.9 ms
//! against faer's 32.4-37.6 ms, best 22.4-23.0 ms against 23.5-24.7 ms. For `n >= 3456`
//! the trailing update is bound by memory traffic and the driver gains nothing (also
//! tried there, and slower than faer: a left-looking variant and a two-level blocking with
//! 768-1728 wide outer panels), so faer's factorisation is used above
//! [`LOOKAHEAD_MAX_DIM`]. `cargo bench --bench multipole -- factor` reports both (groups
//! `factor` and `factor_faer`).
//!
//! # Determinism
//! Every output column strip is updated by one sequential matrix product per panel, and
//! panels are factored sequentially; the partition depends only on the dimension. Which
//! thread runs a task never changes its arithmetic, so the factor has the same bits at any
//! thread count.

use crate::hydro::HydroError;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltRegularization, cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, MatMut, Par};
use rayon::prelude::*;

/// Largest system dimension factored by the look-ahead driver (dimensionless count).
pub const LOOKAHEAD_MAX_DIM: usize = 2400;

/// Panel width of the look-ahead driver (columns).
const PANEL: usize = 96;

/// Column-strip width of the trailing update (columns).
const STRIP: usize = 160;

/// Workspace for [`cholesky`] (reused between calls of the same dimension).
pub struct Workspace {
    stack: MemBuffer,
    dim: usize,
}

impl Workspace {
    /// An empty workspace; sized on first use.
    pub fn new() -> Self {
        Workspace { stack: MemBuffer::new(StackReq::EMPTY), dim: usize::MAX }
    }

    fn ensure(&mut self, dim: usize, par: Par) {
        if self.dim != dim {
            self.stack = MemBuffer::new(cholesky_in_place_scratch::<f64>(dim.max(PANEL), par, Default::default()));
            self.dim = dim;
        }
    }
}

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace").field("dim", &self.dim).finish_non_exhaustive()
    }
}

/// In-place Cholesky factor `A = L L^T` of the symmetric positive definite `a` (lower
/// triangle read and overwritten with `L`; the strict upper triangle is left
/// unspecified). Entries are dimensionless to this routine (any consistent units).
///
/// Errors: [`HydroError::Breakdown`] naming the first non-positive pivot.
pub fn cholesky(a: MatMut<'_, f64>, ws: &mut Workspace, par: Par) -> Result<(), HydroError> {
    let n = a.nrows();
    ws.ensure(n, par);
    if n <= LOOKAHEAD_MAX_DIM {
        lookahead(a, PANEL, STRIP, &mut ws.stack)
    } else {
        cholesky_in_place(a, LltRegularization::default(), par, MemStack::new(&mut ws.stack), Default::default())
            .map(|_| ())
            .map_err(|e| breakdown(format!("{e}")))
    }
}

fn breakdown(what: String) -> HydroError {
    HydroError::Breakdown(format!("multipole system is not positive definite: {what}"))
}

/// Factor the diagonal block of a panel (`p` is the panel's columns from its diagonal row
/// down, `jb` wide) and solve for the sub-diagonal part: `L_10 = A_10 L_00^{-T}`.
fn factor_panel(mut p: MatMut<'_, f64>, jb: usize, row0: usize, stack: &mut MemBuffer) -> Result<(), HydroError> {
    let m = p.nrows();
    let (mut d, _, mut below, _) = p.as_mut().split_at_mut(jb, jb);
    cholesky_in_place(d.as_mut(), LltRegularization::default(), Par::Seq, MemStack::new(stack), Default::default())
        .map_err(|e| match e {
            faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => {
                breakdown(format!("non-positive pivot at unknown {}", row0 + index))
            }
        })?;
    if m > jb {
        solve_lower_triangular_in_place(d.as_ref(), below.as_mut().transpose_mut(), Par::Seq);
    }
    Ok(())
}

/// Right-looking blocked Cholesky with a look-ahead of one panel.
fn lookahead(mut a: MatMut<'_, f64>, nb: usize, strip: usize, stack: &mut MemBuffer) -> Result<(), HydroError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(());
    }
    let jb0 = nb.min(n);
    factor_panel(a.as_mut().submatrix_mut(0, 0, n, jb0), jb0, 0, stack)?;
    let mut j = 0;
    while j < n {
        let jb = nb.min(n - j);
        let m = n - j - jb;
        if m == 0 {
            break;
        }
        let sub = a.as_mut().submatrix_mut(j, j, n - j, n - j);
        let (pk, rest) = sub.split_at_col_mut(jb);
        let l10 = pk.as_ref().subrows(jb, m);
        let a11 = rest.subrows_mut(jb, m);
        let jb2 = nb.min(m);
        let (mut next, remain) = a11.split_at_col_mut(jb2);
        let (done, ()) = rayon::join(
            || {
                // Panel k+1: its update by panel k, then its own factorisation.
                matmul(next.as_mut(), Accum::Add, l10, l10.subrows(0, jb2).transpose(), -1.0, Par::Seq);
                factor_panel(next, jb2, j + jb, stack)
            },
            || {
                let mut strips = Vec::with_capacity(m.div_ceil(strip));
                let mut rest = remain;
                let mut c0 = jb2;
                while rest.ncols() > 0 {
                    let w = strip.min(rest.ncols());
                    let (h, t) = rest.split_at_col_mut(w);
                    strips.push((c0, w, h));
                    rest = t;
                    c0 += w;
                }
                strips.into_par_iter().for_each(|(c0, w, h)| {
                    // Lower part of the strip only (rows from its diagonal down); the
                    // upper triangle of its diagonal square is computed and ignored.
                    let dst = h.subrows_mut(c0, m - c0);
                    matmul(dst, Accum::Add, l10.subrows(c0, m - c0), l10.subrows(c0, w).transpose(), -1.0, Par::Seq);
                });
            },
        );
        done?;
        j += jb;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// A deterministic SPD matrix `B B^T + n I` (entries of order one).
    fn spd(n: usize) -> Mat<f64> {
        let b = Mat::<f64>::from_fn(n, n, |i, j| (((i * 31 + j * 17) % 23) as f64 - 11.0) / 11.0);
        let mut a = Mat::<f64>::zeros(n, n);
        matmul(a.as_mut(), Accum::Replace, b.as_ref(), b.transpose(), 1.0, Par::Seq);
        for i in 0..n {
            a[(i, i)] += n as f64;
        }
        a
    }

    fn max_reconstruction_error(a: &Mat<f64>, l: &Mat<f64>) -> f64 {
        let n = a.nrows();
        let mut lo = Mat::<f64>::zeros(n, n);
        for j in 0..n {
            for i in j..n {
                lo[(i, j)] = l[(i, j)];
            }
        }
        let mut r = Mat::<f64>::zeros(n, n);
        matmul(r.as_mut(), Accum::Replace, lo.as_ref(), lo.transpose(), 1.0, Par::Seq);
        let mut err = 0.0f64;
        for j in 0..n {
            for i in j..n {
                err = err.max((r[(i, j)] - a[(i, j)]).abs() / a[(i, i)].abs().max(a[(j, j)].abs()));
            }
        }
        err
    }

    #[test]
    fn lookahead_factor_reproduces_the_matrix() {
        // Sizes around the panel and strip widths, including a single panel.
        for n in [1usize, 5, 95, 96, 97, 191, 257, 400] {
            let a = spd(n);
            let mut l = a.clone();
            let mut stack =
                MemBuffer::new(cholesky_in_place_scratch::<f64>(n.max(PANEL), Par::Seq, Default::default()));
            lookahead(l.as_mut(), PANEL, STRIP, &mut stack).unwrap();
            let err = max_reconstruction_error(&a, &l);
            assert!(err < 1e-13, "n = {n}: relative reconstruction error {err:e}");
            for i in 0..n {
                assert!(l[(i, i)] > 0.0);
            }
        }
    }

    #[test]
    fn lookahead_factor_has_the_same_bits_at_any_thread_count() {
        let a = spd(500);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut l = a.clone();
                let mut ws = Workspace::new();
                cholesky(l.as_mut(), &mut ws, Par::rayon(0)).unwrap();
                (0..500)
                    .flat_map(|j| (j..500).map(move |i| (i, j)))
                    .map(|(i, j)| l[(i, j)].to_bits())
                    .collect::<Vec<_>>()
            })
        };
        assert_eq!(run(1), run(2));
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn indefinite_matrix_names_the_failing_unknown() {
        // Positive definite except for a negative pivot at unknown 250 (third panel).
        let mut a = spd(300);
        for j in 0..300 {
            a[(250, j)] = 0.0;
            a[(j, 250)] = 0.0;
        }
        a[(250, 250)] = -1.0;
        let mut ws = Workspace::new();
        let err = cholesky(a.as_mut(), &mut ws, Par::Seq).unwrap_err();
        let msg = format!("{err}");
        assert!(msg.contains("unknown 250"), "{msg}");
    }
}
