//! Rotation to the pair axis: the frame whose `z` axis is the unit vector of a pair's
//! line of centres, and the matrices that rotate real spherical-harmonic coefficients
//! into it (Ivanic and Ruedenberg, J. Phys. Chem. 100, 6342, 1996, with the corrections of
//! J. Phys. Chem. A 102, 9099, 1998: a recursion in `l` costing `O(l^2)` per degree, so
//! `O(L^3)` for all degrees up to `L`).
//!
//! Convention: for a rotation matrix `R` (rows = the new axes in old coordinates, so
//! new coordinates are `x' = R x`), `D^l(R)` satisfies
//! `Y_lm(R^T x') = sum_m' D^l_{m'm} Y_lm'(x')`, i.e. the coefficients `c` of a function
//! `sum_m c_m Y_lm(x)` become `c' = D^l c` in the new frame. `D^1` is `R` with rows and
//! columns reordered to `(y, z, x)` (real harmonics `m = -1, 0, 1`).

/// Rotation whose third row is the unit vector `e` (dimensionless): rows are an
/// orthonormal right-handed frame `(e1, e2, e)`.
pub fn pair_frame(e: [f64; 3]) -> [[f64; 3]; 3] {
    // Pick the coordinate axis least aligned with e for a stable cross product.
    let a = if e[0].abs() <= e[1].abs() && e[0].abs() <= e[2].abs() {
        [1.0, 0.0, 0.0]
    } else if e[1].abs() <= e[2].abs() {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let e1 = normalize(cross(a, e));
    let e2 = cross(e, e1);
    [e1, e2, e]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Real-harmonic rotation matrices `D^l` for `l = 0..=lmax`, each stored row-major
/// `(2l+1) x (2l+1)` with index `m + l`. Reuses `out`'s allocations.
#[inline(always)]
pub fn wigner_real(r: &[[f64; 3]; 3], lmax: usize, out: &mut Vec<Vec<f64>>) {
    out.resize_with(lmax + 1, Vec::new);
    out[0].clear();
    out[0].push(1.0);
    if lmax == 0 {
        return;
    }
    // (y, z, x) <-> m = (-1, 0, 1).
    const P: [usize; 3] = [1, 2, 0];
    let mut r1 = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r1[i][j] = r[P[i]][P[j]];
        }
    }
    {
        let d1 = &mut out[1];
        d1.clear();
        for row in &r1 {
            d1.extend_from_slice(row);
        }
    }
    for l in 2..=lmax {
        let (lo, hi) = out.split_at_mut(l);
        let prev = &lo[l - 1];
        let cur = &mut hi[0];
        let dim = 2 * l + 1;
        cur.clear();
        cur.resize(dim * dim, 0.0);
        let li = l as i64;
        let pl = l - 1;
        let pdim = 2 * pl + 1;
        let rp = |a: i64, b: i64| prev[(a + pl as i64) as usize * pdim + (b + pl as i64) as usize];
        let r1v = |i: i64, j: i64| r1[(i + 1) as usize][(j + 1) as usize];
        let pf = |i: i64, a: i64, b: i64| -> f64 {
            if b == li {
                r1v(i, 1) * rp(a, li - 1) - r1v(i, -1) * rp(a, -li + 1)
            } else if b == -li {
                r1v(i, 1) * rp(a, -li + 1) + r1v(i, -1) * rp(a, li - 1)
            } else {
                r1v(i, 0) * rp(a, b)
            }
        };
        for m in -li..=li {
            for n in -li..=li {
                let d = if m == 0 { 1.0 } else { 0.0 };
                let denom = if n.abs() == li { (2 * li * (2 * li - 1)) as f64 } else { ((li + n) * (li - n)) as f64 };
                let am = m.abs();
                let u = (((li + m) * (li - m)) as f64 / denom).sqrt();
                let v = 0.5 * ((1.0 + d) * ((li + am - 1) * (li + am)) as f64 / denom).sqrt() * (1.0 - 2.0 * d);
                let w = -0.5 * (((li - am - 1) * (li - am)) as f64 / denom).sqrt() * (1.0 - d);
                let mut val = 0.0;
                if u != 0.0 {
                    val += u * pf(0, m, n);
                }
                if v != 0.0 {
                    let vv = if m == 0 {
                        pf(1, 1, n) + pf(-1, -1, n)
                    } else if m > 0 {
                        let d1: f64 = if m == 1 { 1.0 } else { 0.0 };
                        pf(1, m - 1, n) * (1.0 + d1).sqrt() - pf(-1, -m + 1, n) * (1.0 - d1)
                    } else {
                        let d1: f64 = if m == -1 { 1.0 } else { 0.0 };
                        pf(1, m + 1, n) * (1.0 - d1) + pf(-1, -m - 1, n) * (1.0 + d1).sqrt()
                    };
                    val += v * vv;
                }
                if w != 0.0 {
                    let ww =
                        if m > 0 { pf(1, m + 1, n) + pf(-1, -m - 1, n) } else { pf(1, m - 1, n) - pf(-1, -m + 1, n) };
                    val += w * ww;
                }
                cur[(m + li) as usize * dim + (n + li) as usize] = val;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::harmonics::{Legendre, Node, real_ylm};
    use super::*;

    fn node(p: [f64; 3]) -> Node {
        let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        let ct = p[2] / r;
        let st = (1.0 - ct * ct).sqrt();
        let phi = p[1].atan2(p[0]);
        let (sp, cp) = phi.sin_cos();
        Node { r: [p[0] / r, p[1] / r, p[2] / r], et: [ct * cp, ct * sp, -st], ep: [-sp, cp, 0.0], ct, st, phi, w: 0.0 }
    }

    #[test]
    fn wigner_matches_direct_rotation() {
        let r = pair_frame(normalize([0.3, -0.8, 0.52]));
        let mut d = Vec::new();
        wigner_real(&r, 9, &mut d);
        // Y_lm(R^T x') = sum_m' D_{m'm} Y_lm'(x').
        let xp = normalize([0.61, 0.2, -0.4]);
        let x = [0, 1, 2].map(|k| r[0][k] * xp[0] + r[1][k] * xp[1] + r[2][k] * xp[2]);
        let (nx, nxp) = (node(x), node(xp));
        let (lx, lxp) = (Legendre::new(9, nx.ct, nx.st), Legendre::new(9, nxp.ct, nxp.st));
        for l in 0..=9usize {
            let li = l as i64;
            let dim = 2 * l + 1;
            for m in -li..=li {
                let lhs = real_ylm(&lx, &nx, l, m).0;
                let mut rhs = 0.0;
                for mp in -li..=li {
                    rhs += d[l][(mp + li) as usize * dim + (m + li) as usize] * real_ylm(&lxp, &nxp, l, mp).0;
                }
                assert!((lhs - rhs).abs() < 1e-12, "l={l} m={m}: {lhs} vs {rhs}");
            }
        }
    }
}
