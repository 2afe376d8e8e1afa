//! The force-multipole basis on one sphere, the single-sphere operator and the
//! sphere-sphere propagators in the pair frame, precomputed once per truncation order.
//!
//! # Formulation
//! Friction formulation of Cichocki, Felderhof, Hinsen, Wajnryb and Blawzdziewicz
//! (J. Chem. Phys. 100, 3780, 1994): the unknowns are the induced force densities on the
//! sphere surfaces; with stick boundary conditions the fluid velocity
//! `u(x) = sum_q int_{S_q} G(x - y) f_q(y) dS_y` (Oseen tensor
//! `G = (I/r + r r / r^3) / (8 pi eta)`; the single-layer representation is exact for
//! rigid particles, Kim and Karrila 1991, ch. 10) must equal the rigid motion on every
//! surface. Truncating each density to the span of its force multipoles of order
//! `l = 1..L` and projecting the boundary condition on the same functions (the Galerkin
//! form of the moment equations of Cichocki et al.) gives a symmetric positive definite
//! system with `3 L (L + 2)` unknowns per sphere.
//!
//! # Which multipoles order `L` keeps
//! Per sphere, for every `l = 1..L`, all `3 (2l + 1)` vector surface harmonics of degree
//! `l`: `Y_lm rhat`, `grad_s Y_lm`, `rhat x grad_s Y_lm`, `m = -l..l` (the normal density
//! `Y_00 rhat` is in the null space of the single-layer operator and is dropped). In the
//! labels of Cichocki et al. these are the multipoles `(l, m, sigma)`, `sigma = 0, 1, 2`,
//! `l <= L`: `l = 1` gives the force (3), the torque (3) and the `l = 1, sigma = 2` dipole
//! (3); `l = 2` the stresslet, rotlet-quadrupole and the `sigma = 2` quadrupole (15); and
//! so on. HYDROLIB's `lmax` is `L - 1`. Unknowns per sphere: 9, 24, 45, 72, 105, ...
//! for `L = 1, 2, 3, 4, 5`.
//!
//! The basis, per sphere (index `alpha`): `0..3` uniform traction `e_k / (4 pi a^2)`
//! (coefficient = force), `3..6` `3 e_k x rhat / (8 pi a^3)` (coefficient = torque),
//! `6..9` `(2 Y_1m rhat - grad_s Y_1m) / (a sqrt 6)`, then for `l >= 2` the three types
//! L2-normalised on the sphere. The projections of a rigid motion on these are the
//! velocity `U` (rows 0..3), the angular velocity `W` (rows 3..6) and zero elsewhere.
//!
//! # How the matrix elements are computed (exactly)
//! The Oseen tensor is written through the Laplace kernel `K = 1/r`:
//! `8 pi eta G_ij(r) = delta_ij K - r_j d_i K`. For two spheres with centres
//! `X_p = X_q + rho z` (pair frame), the two-centre expansion of `K` (multipole expansion
//! about `X_q`, then the `z`-axis shift theorem of `harmonics`) turns every matrix element
//! into finite sums over solid-harmonic moments of the basis functions, because the
//! moments of a band-limited density vanish beyond its degree. The result is an exact
//! polynomial in `1/rho`: `B_ab(rho) = sum_k V_k[a][b] rho^{-k}`, `k = 1..2 L + 7`,
//! with coefficients computed once here by a product quadrature that is exact for the
//! polynomial integrands. In the pair frame `B` couples only equal `|m|`, so it is stored
//! sparsely. The single-sphere block uses the exterior multipole expansion of the same
//! kernels evaluated on the surface (continuous single layer).

use super::harmonics::{Legendre, harmonics, real_ylm, regular, singular, sphere_quadrature};
use crate::units::{ETA, RADIUS};
use std::f64::consts::PI;

/// Tag separating self-block sources from propagator sources in
/// [`Tables::pair_gather`].
pub const SELF_TAG: u32 = 1 << 31;

/// How a group of basis coefficients rotates: as a Cartesian vector (`R`) or as real
/// harmonics of degree `l` (`D^l`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GroupKind {
    /// Cartesian 3-vector (force or torque coefficients).
    Cart,
    /// Real spherical harmonics of degree `l`.
    Wigner(usize),
}

/// A contiguous block of basis functions that rotates together.
#[derive(Clone, Copy, Debug)]
pub struct Group {
    /// First index.
    pub start: usize,
    /// Number of functions.
    pub len: usize,
    /// Rotation law.
    pub kind: GroupKind,
}

/// Everything that depends only on the truncation order `L`.
#[derive(Debug)]
pub struct Tables {
    /// Truncation order.
    pub order: usize,
    /// Unknowns per sphere, `3 L (L + 2)`.
    pub nb: usize,
    /// Rotation groups of the basis.
    pub groups: Vec<Group>,
    /// `group_of[alpha] = (group index, index within group)`.
    pub group_of: Vec<(usize, usize)>,
    /// Single-sphere block (dense, row-major `nb x nb`), units of `v_b / mg` scaled by the
    /// basis normalisation (force-force block `1/3`, torque-torque block `1`).
    pub self_block: Vec<f64>,
    /// Highest power of `1/rho` in the propagator.
    pub kmax: usize,
    /// Propagator entries `(a, b)` (pair frame), sorted by `a`.
    pub entries: Vec<(u32, u32)>,
    /// `coef[e * (kmax + 1) + k]`: coefficient of `rho^{-k}` (rho in `d`).
    pub coef: Vec<f64>,
    /// The same, transposed: `coef_t[k * entries.len() + e]` (for vectorised evaluation).
    pub coef_t: Vec<f64>,
    /// CSR row starts into `entries` for each `a` (length `nb + 1`).
    pub row_start: Vec<usize>,
    /// Where each entry lands in `E = B D` (see `assembly::lab_block`), by entry:
    /// `(offset a * nb + start of b's group, rotation slot, index of b in its group,
    /// group length)`; slot 0 is the Cartesian rotation, slot `l` the `D^l` of a
    /// harmonic group.
    pub entry_target: Vec<(u32, u8, u8, u8)>,
    /// Connected components (in the pair frame) of the two-sphere system that contain a
    /// force or torque unknown: indices into `0..2 nb` (sphere p first, then q), ordered
    /// with the force/torque unknowns last.
    pub pair_components: Vec<Vec<usize>>,
    /// For each pair component, how to fill the lower triangle of its dense matrix:
    /// `(position i * n + j, source)` with `source < SELF_TAG` an index into
    /// `self_block`, else `source - SELF_TAG` an index into `entries` (propagator).
    pub pair_gather: Vec<Vec<(u32, u32)>>,
    /// Largest propagator magnitude (at contact) found between unequal `|m|`, which the
    /// axial symmetry of the pair makes zero: a check of the tables (dimensionless).
    pub selection_residual: f64,
}

/// `|m|` label of each basis function (for the pair-frame selection rule).
fn m_labels(order: usize) -> Vec<usize> {
    let mut v = vec![1, 1, 0, 1, 1, 0, 1, 0, 1];
    for l in 2..=order {
        for _ in 0..3 {
            for m in -(l as i64)..=(l as i64) {
                v.push(m.unsigned_abs() as usize);
            }
        }
    }
    v
}

/// Evaluate every basis function (3 Cartesian components, units `1/d^2`-ish densities)
/// at a node of the unit sphere (point `a * r`).
fn basis_at(order: usize, leg: &Legendre, nd: &super::harmonics::Node, out: &mut Vec<[f64; 3]>) {
    out.clear();
    let a = RADIUS;
    let r = nd.r;
    let cross =
        |u: [f64; 3], v: [f64; 3]| [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 1.0 / (4.0 * PI * a * a);
        out.push(e);
    }
    for k in 0..3 {
        let mut e = [0.0; 3];
        e[k] = 3.0 / (8.0 * PI * a * a * a);
        out.push(cross(e, r));
    }
    for m in -1..=1 {
        let (y, g) = real_ylm(leg, nd, 1, m);
        let c = 1.0 / (a * 6f64.sqrt());
        out.push([0, 1, 2].map(|k| c * (2.0 * y * r[k] - g[k])));
    }
    for l in 2..=order {
        let li = l as i64;
        let cg = 1.0 / (a * ((l * (l + 1)) as f64).sqrt());
        let mut ys = Vec::with_capacity(2 * l + 1);
        for m in -li..=li {
            ys.push(real_ylm(leg, nd, l, m));
        }
        for (y, _) in &ys {
            out.push([0, 1, 2].map(|k| y * r[k] / a));
        }
        for (_, g) in &ys {
            out.push([0, 1, 2].map(|k| g[k] * cg));
        }
        for (_, g) in &ys {
            let c = cross(r, *g);
            out.push([0, 1, 2].map(|k| c[k] * cg));
        }
    }
}

/// Dense moments of the basis against solid harmonics, arrays `[harmonic][alpha]`.
struct Moments {
    /// `int phi_k R_t dS`, k = 0..3.
    m: [Vec<f64>; 3],
    /// `int (xi . phi) R_t dS`.
    q: Vec<f64>,
    /// `int xi_l (phi . grad R_t) dS`, l = 0..3.
    n: [Vec<f64>; 3],
    /// `int phi . grad R_t dS`.
    p: Vec<f64>,
}

impl Tables {
    /// Build the tables for order `order` (1..=MAX_ORDER; not checked here).
    pub fn build(order: usize) -> Tables {
        let a = RADIUS;
        let nb = 3 * order * (order + 2);
        let nh_deg = order + 3;
        let harms = harmonics(nh_deg);
        let nh = harms.len();
        let quad = sphere_quadrature(order + 6, 2 * order + 12);
        let mlab = m_labels(order);
        assert_eq!(mlab.len(), nb);

        // Groups.
        let mut groups = vec![
            Group { start: 0, len: 3, kind: GroupKind::Cart },
            Group { start: 3, len: 3, kind: GroupKind::Cart },
            Group { start: 6, len: 3, kind: GroupKind::Wigner(1) },
        ];
        let mut s = 9;
        for l in 2..=order {
            for _ in 0..3 {
                groups.push(Group { start: s, len: 2 * l + 1, kind: GroupKind::Wigner(l) });
                s += 2 * l + 1;
            }
        }
        let mut group_of = vec![(0, 0); nb];
        for (gi, g) in groups.iter().enumerate() {
            for i in 0..g.len {
                group_of[g.start + i] = (gi, i);
            }
        }

        // Moments (regular harmonics) and singular projections for the self block.
        let z = || vec![0.0; nh * nb];
        let mut mo = Moments { m: [z(), z(), z()], q: z(), n: [z(), z(), z()], p: z() };
        let mut im = [z(), z(), z()];
        let mut inn = [z(), z(), z()];
        let mut ip = z();
        let mut phi = Vec::with_capacity(nb);
        for nd in &quad {
            let leg = Legendre::new(nh_deg + 1, nd.ct, nd.st);
            basis_at(order, &leg, nd, &mut phi);
            let ds = a * a * nd.w;
            let xi = [a * nd.r[0], a * nd.r[1], a * nd.r[2]];
            for (t, &h) in harms.iter().enumerate() {
                let (rv, rg) = regular(&leg, nd, a, h);
                let (sv, sg) = singular(&leg, nd, a, h);
                let row = t * nb;
                for (b, f) in phi.iter().enumerate() {
                    let xf = xi[0] * f[0] + xi[1] * f[1] + xi[2] * f[2];
                    let fg = f[0] * rg[0] + f[1] * rg[1] + f[2] * rg[2];
                    let fs = f[0] * sg[0] + f[1] * sg[1] + f[2] * sg[2];
                    for k in 0..3 {
                        mo.m[k][row + b] += ds * f[k] * rv;
                        mo.n[k][row + b] += ds * xi[k] * fg;
                        im[k][row + b] += ds * f[k] * sv;
                        inn[k][row + b] += ds * xi[k] * fs;
                    }
                    mo.q[row + b] += ds * xf * rv;
                    mo.p[row + b] += ds * fg;
                    ip[row + b] += ds * fs;
                }
            }
        }
        let c8 = 1.0 / (8.0 * PI * ETA);

        // Nonzero lists per harmonic.
        let nz = |arrs: &[&Vec<f64>], t: usize| -> Vec<usize> {
            let mut mx = 0.0f64;
            for arr in arrs {
                for b in 0..nb {
                    mx = mx.max(arr[t * nb + b].abs());
                }
            }
            (0..nb).filter(|&b| arrs.iter().any(|arr| arr[t * nb + b].abs() > 1e-13 * mx && mx > 0.0)).collect()
        };
        let src_lists: Vec<Vec<usize>> = (0..nh).map(|t| nz(&[&mo.m[0], &mo.m[1], &mo.m[2], &mo.q], t)).collect();
        let tst_lists: Vec<Vec<usize>> =
            (0..nh).map(|t| nz(&[&mo.m[0], &mo.m[1], &mo.m[2], &mo.n[0], &mo.n[1], &mo.n[2], &mo.p], t)).collect();
        let sng_lists: Vec<Vec<usize>> =
            (0..nh).map(|t| nz(&[&im[0], &im[1], &im[2], &inn[0], &inn[1], &inn[2], &ip], t)).collect();

        // Self block: 8 pi eta S_ab = sum_t w [ sum_k Im_k[a] M_k[b] - sum_l In_l[a] M_l[b] + Ip[a] Q[b] ].
        let mut self_block = vec![0.0; nb * nb];
        for (t, h) in harms.iter().enumerate() {
            let w = if h.m == 0 { 1.0 } else { 2.0 } * c8;
            let row = t * nb;
            for &al in &sng_lists[t] {
                for &be in &src_lists[t] {
                    let mut v = ip[row + al] * mo.q[row + be];
                    for k in 0..3 {
                        v += (im[k][row + al] - inn[k][row + al]) * mo.m[k][row + be];
                    }
                    self_block[al * nb + be] += w * v;
                }
            }
        }
        // Symmetrise (it is symmetric to rounding) and drop rounding-level entries.
        let smax = self_block.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..nb {
            for j in 0..i {
                let v = 0.5 * (self_block[i * nb + j] + self_block[j * nb + i]);
                let v = if v.abs() < 1e-14 * smax { 0.0 } else { v };
                self_block[i * nb + j] = v;
                self_block[j * nb + i] = v;
            }
        }

        // Propagator coefficients, accumulated densely over all (a, b): individual
        // harmonic terms couple unequal |m|, which cancel only in the sum over parts.
        let kmax = 2 * nh_deg + 1;
        let kk = kmax + 1;
        let mut dense = vec![0.0; nb * nb * kk];
        // Pairs (t = source harmonic at X_q, j = test harmonic at X_p) with equal (m, part).
        for (t, ht) in harms.iter().enumerate() {
            for (j, hj) in harms.iter().enumerate() {
                if ht.m != hj.m || ht.part != hj.part {
                    continue;
                }
                let w = if ht.m == 0 { 1.0 } else { 2.0 };
                let sign = if (hj.n + hj.m) % 2 == 0 { 1.0 } else { -1.0 };
                let c = c8 * w * sign * super::harmonics::factorial(ht.n + hj.n);
                let k1 = ht.n + hj.n + 1;
                let k0 = ht.n + hj.n;
                let (rt, rj) = (t * nb, j * nb);
                for &al in &tst_lists[j] {
                    let ma = [mo.m[0][rj + al], mo.m[1][rj + al], mo.m[2][rj + al]];
                    let na = [mo.n[0][rj + al], mo.n[1][rj + al], mo.n[2][rj + al]];
                    let pa = mo.p[rj + al];
                    for &be in &src_lists[t] {
                        let mb = [mo.m[0][rt + be], mo.m[1][rt + be], mo.m[2][rt + be]];
                        let qb = mo.q[rt + be];
                        let v1 = (ma[0] - na[0]) * mb[0] + (ma[1] - na[1]) * mb[1] + (ma[2] - na[2]) * mb[2] + pa * qb;
                        let v0 = -pa * mb[2];
                        let e = (al * nb + be) * kk;
                        dense[e + k1] += c * v1;
                        dense[e + k0] += c * v0;
                    }
                }
            }
        }
        // Keep the entries that do not vanish (the |m| selection rule and the reflection
        // parity make most of them zero); record how well the selection rule holds.
        let scale: Vec<f64> = (0..kk).map(|k| (2.0 * a).powi(-(k as i32))).collect();
        let mut e2 = Vec::new();
        let mut c2 = Vec::new();
        let mut selection_residual = 0.0f64;
        for al in 0..nb {
            for be in 0..nb {
                let e = (al * nb + be) * kk;
                let mag: f64 = (0..kk).map(|k| dense[e + k].abs() * scale[k]).sum();
                if mlab[al] != mlab[be] {
                    selection_residual = selection_residual.max(mag);
                } else if mag > 1e-14 {
                    e2.push((al as u32, be as u32));
                    c2.extend_from_slice(&dense[e..e + kk]);
                }
            }
        }
        drop(dense);
        let ne = e2.len();
        let mut coef_t = vec![0.0; ne * kk];
        for e in 0..ne {
            for k in 0..kk {
                coef_t[k * ne + e] = c2[e * kk + k];
            }
        }
        let mut row_start = vec![0usize; nb + 1];
        for &(al, _) in &e2 {
            row_start[al as usize + 1] += 1;
        }
        for i in 0..nb {
            row_start[i + 1] += row_start[i];
        }

        // Connected components of the two-sphere system in the pair frame.
        let mut parent: Vec<usize> = (0..2 * nb).collect();
        fn find(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        let unite = |p: &mut Vec<usize>, i: usize, j: usize| {
            let (ri, rj) = (find(p, i), find(p, j));
            if ri != rj {
                p[ri] = rj;
            }
        };
        for i in 0..nb {
            for j in 0..nb {
                if self_block[i * nb + j] != 0.0 {
                    unite(&mut parent, i, j);
                    unite(&mut parent, nb + i, nb + j);
                }
            }
        }
        for &(al, be) in &e2 {
            unite(&mut parent, al as usize, nb + be as usize);
        }
        let mut comps: Vec<Vec<usize>> = Vec::new();
        let mut root_of = std::collections::HashMap::new();
        for i in 0..2 * nb {
            let r = find(&mut parent, i);
            let c = *root_of.entry(r).or_insert_with(|| {
                comps.push(Vec::new());
                comps.len() - 1
            });
            comps[c].push(i);
        }
        let is_ft = |i: usize| (i % nb) < 6;
        let mut pair_components: Vec<Vec<usize>> = comps
            .into_iter()
            .filter(|c| c.iter().any(|&i| is_ft(i)))
            .map(|c| {
                let mut x: Vec<usize> = c.iter().copied().filter(|&i| !is_ft(i)).collect();
                x.extend(c.iter().copied().filter(|&i| is_ft(i)));
                x
            })
            .collect();
        pair_components.sort();
        let entry_of = |al: usize, be: usize| -> Option<usize> {
            let row = &e2[row_start[al]..row_start[al + 1]];
            row.binary_search_by_key(&(be as u32), |e| e.1).ok().map(|k| row_start[al] + k)
        };
        let pair_gather = pair_components
            .iter()
            .map(|comp| {
                let n = comp.len();
                let mut g = Vec::new();
                for (i, &u) in comp.iter().enumerate() {
                    for (j, &v) in comp.iter().enumerate().take(i + 1) {
                        let (su, au) = (u / nb, u % nb);
                        let (sv, av) = (v / nb, v % nb);
                        let pos = (i * n + j) as u32;
                        if su == sv {
                            if self_block[au * nb + av] != 0.0 {
                                g.push((pos, (au * nb + av) as u32));
                            }
                        } else {
                            // Cross block: B_ab with a on sphere p (index 0), b on q.
                            let (a0, b0) = if su == 0 { (au, av) } else { (av, au) };
                            if let Some(e) = entry_of(a0, b0) {
                                g.push((pos, SELF_TAG + e as u32));
                            }
                        }
                    }
                }
                g
            })
            .collect();

        let entry_target = e2
            .iter()
            .map(|&(a, b)| {
                let (g, ip) = group_of[b as usize];
                let grp = groups[g];
                let slot = match grp.kind {
                    GroupKind::Cart => 0u8,
                    GroupKind::Wigner(l) => l as u8,
                };
                ((a as usize * nb + grp.start) as u32, slot, ip as u8, grp.len as u8)
            })
            .collect();
        Tables {
            order,
            nb,
            groups,
            entry_target,
            group_of,
            self_block,
            kmax,
            entries: e2,
            coef: c2,
            row_start,
            coef_t,
            pair_components,
            pair_gather,
            selection_residual,
        }
    }

    /// Pair-frame propagator `B(rho)` for sphere `p` at `rho z` and `q` at the origin
    /// (`rho` in `d`), written into `out` (one value per entry of [`Tables::entries`]).
    #[inline(always)]
    pub fn propagator(&self, rho: f64, out: &mut Vec<f64>) {
        let kk = self.kmax + 1;
        let pw = powers(rho, kk);
        let ne = self.entries.len();
        out.clear();
        out.resize(ne, 0.0);
        // Sum over k in increasing order for every entry (the order `entry_value` uses).
        for (k, &p) in pw[..kk].iter().enumerate() {
            let row = &self.coef_t[k * ne..(k + 1) * ne];
            for (o, c) in out.iter_mut().zip(row) {
                *o += p * c;
            }
        }
    }

    /// Propagator value of one entry, summed in the same order as [`Tables::propagator`]
    /// (so both agree bitwise); `pw` from [`powers`].
    #[inline]
    pub fn entry_value(&self, e: usize, pw: &[f64; 64]) -> f64 {
        let kk = self.kmax + 1;
        let mut acc = 0.0;
        for (c, p) in self.coef[e * kk..(e + 1) * kk].iter().zip(&pw[..kk]) {
            acc += p * c;
        }
        acc
    }
}

/// `rho^{-k}` for `k = 0..kk` (`kk <= 64`), by repeated multiplication.
#[inline(always)]
pub fn powers(rho: f64, kk: usize) -> [f64; 64] {
    let inv = 1.0 / rho;
    let mut pw = [0.0f64; 64];
    let mut v = 1.0;
    for p in pw.iter_mut().take(kk) {
        *p = v;
        v *= inv;
    }
    pw
}
