//! Exact bispherical-coordinate solution of the transverse (azimuthal mode `m = 1`)
//! problems of two equal spheres: the functions `Y11A, Y12A, Y11B, Y12B, Y11C, Y12C`.
//!
//! The method is that of O'Neill (Mathematika 11, 67, 1964), Goldman, Cox & Brenner
//! (Chem. Eng. Sci. 22, 637, 1967) for a sphere next to a plane and O'Neill & Majumdar
//! (ZAMP 21, 164 and 180, 1970) for two spheres; the formulas below were derived for this
//! crate (and checked symbolically and in 30-digit arithmetic) rather than taken from
//! those papers.
//!
//! # Formulation (all lengths in units of the focal length `c = a sinh(alpha)`)
//!
//! Bispherical coordinates `(xi, eta, phi)`, `mu = cos(eta)`, `h = cosh(xi) - mu`: `z = sinh
//! (xi)/h`, `rho = sin(eta)/h`, sphere 1 is `xi = +alpha`, sphere 2 `xi = -alpha`, with
//! `cosh(alpha) = s/2` (`s = r/a`), radius `a = 1/sinh(alpha)`, centres `z = +-coth(alpha)`,
//! so `d = -e_z`. The Stokes flow is written `u = x P/2 + w` (`P` = pressure/viscosity,
//! `P` and `w` harmonic, continuity `(3P + x.grad P)/2 + div w = 0`). For motion along `x`
//! (translation `U e_x`, rotation `Omega e_y`) `P = P1 cos(phi)`, `w_x + i w_y = W0 + W2
//! e^(2 i phi)`, `w_z = Wz cos(phi)`, each of the form `h^(1/2) sum_n f_n(xi) P_n^m(mu)`
//! with `m = 1, 0, 2, 1` (Ferrers functions without the Condon-Shortley phase) and
//! `f_n = A_n cosh((n+1/2) xi)` or `A_n sinh((n+1/2) xi)`. With `F^(m,+-)_n = h^(1/2)
//! e^(+-(n+1/2) xi) P_n^m(mu)` the exact identities
//! - `d_z F^(m,+)_n = -(n-m+1)/2 F_(n+1) + (n+1/2) F_n - (n+m)/2 F_(n-1)`,
//! - `(x.grad) F^(m,+)_n = -(n-m+1)/2 F_(n+1) - 1/2 F_n + (n+m)/2 F_(n-1)`,
//! - `(d_rho - m/rho) F^(m,+)_n = -1/2 F^(m+1)_(n+1) + F^(m+1)_n - 1/2 F^(m+1)_(n-1)`,
//! - `(d_rho + m/rho) F^(m,+)_n = (n+m)(n+m-1)/2 F^(m-1)_(n-1) - (n+m)(n-m+1) F^(m-1)_n
//!   + (n-m+1)(n-m+2)/2 F^(m-1)_(n+1)`
//!
//! (and their mirror images for `F^-`) turn continuity into one three-term relation per
//! degree `n >= 1` among the `e^(+(n+1/2) xi)` coefficients. The no-slip conditions on
//! `xi = alpha` (`u_x + i u_y` has parts `m = 0`: `rho P1/4 + W0 = U + Omega (z - z_1)`,
//! and `m = 2`: `rho P1/4 + W2 = 0`; `u_z`: `z P1/2 + Wz = -Omega rho`) are divided by
//! `h^(1/2)`, multiplied by `cosh(alpha) - mu`, and projected on `P_n^m` with the
//! recurrences for `mu P_n^m` and `sin(eta) P_n^m`, using `(cosh(alpha) - mu)^(-1/2) =
//! sqrt(2) sum e^(-(n+1/2) alpha) P_n(mu)`. Equal spheres separate by mirror symmetry into
//! an "even" class (`P1, W0, W2` even in `xi`, `Wz` odd: equal translations,
//! counter-rotation) and an "odd" class (equal and opposite translations, co-rotation).
//! Each class is a block-tridiagonal system (4 x 4 blocks, unknowns the boundary values
//! `f_n(alpha)` of the four functions at degree `n`) with two right-hand sides
//! (translation, rotation), truncated at degree `N`, solved by block elimination with
//! partial pivoting inside the blocks; the force and torque functionals are accumulated
//! during the forward sweep (as affine functions of the next unknown), so there is no back
//! substitution and no per-degree storage. All hyperbolic functions appear only as scaled
//! ratios `cosh(x) e^-x`, `sinh(x) e^-x`, so nothing overflows.
//!
//! # The recurrences
//!
//! With `C = cosh(alpha)`, `S = sinh(alpha)`, `e_n = e^(-(n+1/2) alpha)`, `beta_n =
//! 1/(2n-1) - e^(-2 alpha)/(2n+3)` (evaluated as `(1 - e^(-2 alpha))/(2n+3) +
//! 4/((2n-1)(2n+3))`), and `P_n, W0_n, W2_n, Wz_n` the boundary values `f_n(alpha)`
//! (`P_0 = Wz_0 = W2_0 = W2_1 = 0`), for translation `U = 1` / rotation `Omega = 1`:
//! - `m = 0`, `n >= 0`: `[(n+1)(n+2)/(2n+3) P_(n+1) - (n-1)n/(2n-1) P_(n-1)]/4 + C W0_n -
//!   n/(2n-1) W0_(n-1) - (n+1)/(2n+3) W0_(n+1) = -(sqrt(2)/2) e_(n-1) beta_n` /
//!   `(sqrt(2)/S) [S^2 e_n + (C/2) e_(n-1) beta_n]`;
//! - `m = 2`, `n >= 2`: `[P_(n-1)/(2n-1) - P_(n+1)/(2n+3)]/4 + C W2_n - (n-2)/(2n-1)
//!   W2_(n-1) - (n+3)/(2n+3) W2_(n+1) = 0`;
//! - `u_z`, `n >= 1`: `(S/2) P_n + C Wz_n - (n-1)/(2n-1) Wz_(n-1) - (n+2)/(2n+3) Wz_(n+1)
//!   = 0` / `-sqrt(2) e_(n-1) beta_n`;
//! - continuity, `n >= 1`, in the `e^+` coefficients `p_n = P_n/(2 g(alpha_n))` etc.
//!   (`g = cosh` or `sinh` as the function's parity, `alpha_n = (n+1/2) alpha`): `[5 p_n -
//!   (n-1) p_(n-1) + (n+2) p_(n+1)]/4 + [2 w0_n - w0_(n-1) - w0_(n+1)]/2 + [(n-2)(n-1)
//!   w2_(n-1) - 2(n+2)(n-1) w2_n + (n+3)(n+2) w2_(n+1)]/2 + (n+1/2) wz_n - [(n-1)
//!   wz_(n-1) + (n+2) wz_(n+1)]/2 = 0`.
//!
//! # Force and torque
//!
//! The `e^(+(n+1/2) xi)` part of the flow is by itself a Stokes flow, regular outside a
//! small neighbourhood of the focus inside sphere 1; the `e^-` part is regular inside
//! sphere 1. So the force and torque sphere 1 exerts on the fluid are those of the `e^+`
//! part at infinity. With `p_n, w0_n, wz_n` its coefficients (`c = 1`, viscosity 1):
//! `F_x = 4 pi sqrt(2) sum n(n+1) p_n` (the pressure dipole: `F^(1,+)_n cos(phi) ~
//! sqrt(2) n(n+1) x/r^3`), and about the origin `T_y = 4 pi sqrt(2) [sum (2n+1) w0_n - sum
//! n(n+1) wz_n]` (the antisymmetric part of the `r^-2` term of `w`: `F^(0,+)_n ~
//! sqrt(2)/r + sqrt(2)(2n+1) z/r^3`), so about the centre of sphere 1 `T_1 = T_y -
//! coth(alpha) F_x`. Then, with `a = 1/sinh(alpha)` and `d = -e_z` (`U x d = U e_y`, `d x
//! (Omega e_y) = Omega e_x`), per unit velocity or angular velocity:
//! - even class: `Y11A + Y12A = F_x/(6 pi a)`, `Y11B + Y12B = T_1/(4 pi a^2)` (translation);
//!   `Y11B + Y12B = F_x/(4 pi a^2)`, `Y11C - Y12C = T_1/(8 pi a^3)` (counter-rotation);
//! - odd class: `Y11A - Y12A`, `Y11B - Y12B` likewise (opposite translations); `Y11B -
//!   Y12B = F_x/(4 pi a^2)`, `Y11C + Y12C = T_1/(8 pi a^3)` (co-rotation).
//!
//! The two routes to `Y^B` (torque on a translating pair, force on a rotating pair) are
//! independent outputs of the solve and agree by the reciprocal theorem; this module
//! returns both, [`super::exact`] uses the torque route.
//!
//! # Truncation and accuracy
//!
//! The coefficients decay like `e^(-2 n alpha)` (times powers of `n`); the default
//! truncation is `N = 24/alpha + 20` (`alpha ~ sqrt(s - 2)` near contact), about 1700
//! degrees at a gap of 1e-4 d. See [`super`] for the measured accuracy and cost.

use crate::hydro::HydroError;

/// The six transverse resistance functions of two equal spheres (dimensionless, JO 1984
/// normalisation: `Y^A` by `6 pi mu a`, `Y^B` by `4 pi mu a^2`, `Y^C` by `8 pi mu a^3`;
/// signs as in [`super::Resistance`]), from the bispherical solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransverseY {
    /// `Y11A` (dimensionless).
    pub y11a: f64,
    /// `Y12A` (dimensionless).
    pub y12a: f64,
    /// `Y11B` from the torque on translating spheres (dimensionless).
    pub y11b: f64,
    /// `Y12B` from the torque on translating spheres (dimensionless).
    pub y12b: f64,
    /// `Y11C` (dimensionless).
    pub y11c: f64,
    /// `Y12C` (dimensionless).
    pub y12c: f64,
    /// `Y11B` from the force on rotating spheres (reciprocity check; dimensionless).
    pub y11b_from_force: f64,
    /// `Y12B` from the force on rotating spheres (reciprocity check; dimensionless).
    pub y12b_from_force: f64,
    /// Truncation: the highest Legendre degree `N` kept (degrees `0..=N`).
    pub terms: usize,
}

/// Largest truncation accepted (working memory 24 bytes per degree).
const MAX_TERMS: usize = 20_000;

/// Largest `xi = s - 2` accepted (gap 2 d): farther apart the small functions (`Y^B`,
/// `Y12C`) are differences of much larger class values and lose relative accuracy (2e-13
/// at this limit, 2e-11 at a gap of 10 d); [`super::exact`] uses the series there.
const MAX_XI: f64 = 4.0;

/// Default truncation degree at `alpha` (dimensionless).
fn default_terms(alpha: f64) -> usize {
    (24.0 / alpha).ceil() as usize + 20
}

/// `Y` functions at `xi = s - 2 > 0` (`s = r/a`, dimensionless) with the default
/// truncation.
///
/// Errors: [`HydroError::Unsupported`] for `xi` not in `(0, 4]` (gaps up to 2 d) or a
/// truncation above 20 000 degrees (gaps below about 1e-6 d); [`HydroError::Breakdown`]
/// if the elimination meets a singular block or produces non-finite numbers.
pub fn transverse_y(xi: f64) -> Result<TransverseY, HydroError> {
    if !(xi > 0.0 && xi <= MAX_XI) {
        return Err(HydroError::Unsupported(format!(
            "transverse two-sphere solution needs 0 < xi = s - 2 <= {MAX_XI}, got {xi}"
        )));
    }
    let alpha = super::bispherical::alpha_of_xi(xi);
    transverse_y_with_terms(xi, default_terms(alpha))
}

/// As [`transverse_y`] with the truncation degree `terms` (Legendre degrees `0..=terms`)
/// chosen by the caller (for convergence checks).
///
/// Errors: as [`transverse_y`], and [`HydroError::Unsupported`] for `terms` outside
/// `2..=20000`.
pub fn transverse_y_with_terms(xi: f64, terms: usize) -> Result<TransverseY, HydroError> {
    if !(xi > 0.0 && xi <= MAX_XI) {
        return Err(HydroError::Unsupported(format!(
            "transverse two-sphere solution needs 0 < xi = s - 2 <= {MAX_XI}, got {xi}"
        )));
    }
    if !(2..=MAX_TERMS).contains(&terms) {
        return Err(HydroError::Unsupported(format!(
            "transverse two-sphere truncation {terms} outside 2..={MAX_TERMS} (xi = {xi})"
        )));
    }
    let g = Geometry::new(xi, terms);
    let [even, odd] = solve(&g, terms)?;
    let pi = std::f64::consts::PI;
    let sh = g.sh;
    // a = 1/sinh(alpha): 6 pi a = 6 pi / sh, 4 pi a^2 = 4 pi / sh^2, 8 pi a^3 = 8 pi / sh^3
    let ya_p = even.trans.force * sh / (6.0 * pi);
    let ya_m = odd.trans.force * sh / (6.0 * pi);
    let yb_p = even.trans.torque * sh * sh / (4.0 * pi);
    let yb_m = odd.trans.torque * sh * sh / (4.0 * pi);
    let ybf_p = even.rot.force * sh * sh / (4.0 * pi);
    let ybf_m = odd.rot.force * sh * sh / (4.0 * pi);
    let yc_m = even.rot.torque * sh * sh * sh / (8.0 * pi);
    let yc_p = odd.rot.torque * sh * sh * sh / (8.0 * pi);
    let out = TransverseY {
        y11a: 0.5 * (ya_p + ya_m),
        y12a: 0.5 * (ya_p - ya_m),
        y11b: 0.5 * (yb_p + yb_m),
        y12b: 0.5 * (yb_p - yb_m),
        y11c: 0.5 * (yc_p + yc_m),
        y12c: 0.5 * (yc_p - yc_m),
        y11b_from_force: 0.5 * (ybf_p + ybf_m),
        y12b_from_force: 0.5 * (ybf_p - ybf_m),
        terms,
    };
    let all = [out.y11a, out.y12a, out.y11b, out.y12b, out.y11c, out.y12c, out.y11b_from_force, out.y12b_from_force];
    if all.iter().any(|v| !v.is_finite()) {
        return Err(HydroError::Breakdown(format!("non-finite transverse two-sphere resistance at xi = {xi}")));
    }
    Ok(out)
}

/// Geometry of the pair in focal units (`c = 1`) and the exponentials of each degree.
struct Geometry {
    alpha: f64,
    /// `cosh(alpha) = s/2`.
    ch: f64,
    /// `sinh(alpha) = c/a`.
    sh: f64,
    /// `1 - e^(-2 alpha)`.
    one_m_t2: f64,
    /// `e^alpha`, `e^-alpha`.
    ep: f64,
    em: f64,
    /// `e_n = e^(-(n + 1/2) alpha)` at index `n + 1`, `n = -1..=terms + 1`.
    e: Vec<f64>,
    /// `1/(cosh(x_m) e^(-x_m))` and `1/(sinh(x_m) e^(-x_m))`, `x_m = (m + 1/2) alpha`,
    /// `m = 0..=terms + 1`.
    igc: Vec<f64>,
    igs: Vec<f64>,
}

impl Geometry {
    fn new(xi: f64, terms: usize) -> Geometry {
        let alpha = super::bispherical::alpha_of_xi(xi);
        // e_n by the recurrence e_n = e_(n-1) e^-alpha, re-anchored with exp() every 16
        // degrees (relative error below 1e-15); 1 - e^(-(2m+1) alpha) = 1 - e_m^2 by
        // expm1 where that difference is small
        let em = (-alpha).exp();
        let mut e: Vec<f64> = Vec::with_capacity(terms + 3);
        for i in 0..terms + 3 {
            let x = i as f64 - 0.5;
            e.push(if i % 16 == 0 { (-x * alpha).exp() } else { e[i - 1] * em });
        }
        let mut igc = Vec::with_capacity(terms + 2);
        let mut igs = Vec::with_capacity(terms + 2);
        for m in 0..terms + 2 {
            let em2 = e[m + 1] * e[m + 1];
            let x2 = (2.0 * m as f64 + 1.0) * alpha;
            igc.push(2.0 / (1.0 + em2));
            igs.push(if x2 < 1.0 { -2.0 / (-x2).exp_m1() } else { 2.0 / (1.0 - em2) });
        }
        Geometry {
            alpha,
            ch: 1.0 + 0.5 * xi,
            sh: alpha.sinh(),
            one_m_t2: -(-2.0 * alpha).exp_m1(),
            ep: alpha.exp(),
            em,
            e,
            igc,
            igs,
        }
    }

    /// `e_n = e^(-(n + 1/2) alpha)` for `n >= -1`.
    fn e(&self, n: i64) -> f64 {
        self.e[(n + 1) as usize]
    }

    /// `1/(g_k(x_m) e^(-x_m))` for unknown `k` of `class` at degree `m`.
    fn inv_scaled_g(&self, class: usize, k: usize, m: usize) -> f64 {
        if is_cosh(class, k) { self.igc[m] } else { self.igs[m] }
    }
}

/// Mirror-symmetry classes of the flow: `EVEN` has `P1, W0, W2` even in `xi` and `Wz` odd
/// (equal translations, counter-rotation), `ODD` the reverse (opposite translations,
/// co-rotation).
const EVEN: usize = 0;
const ODD: usize = 1;

/// Unknowns per degree: boundary values of `P1, W0, W2, Wz`.
const P: usize = 0;
const W0: usize = 1;
const W2: usize = 2;
const WZ: usize = 3;

/// Whether unknown `k` of `class` is a `cosh` (else `sinh`) function of `xi`.
fn is_cosh(class: usize, k: usize) -> bool {
    (k == WZ) == (class == ODD)
}

/// Force (along x) and torque (along y, about the sphere's centre) exerted on the fluid by
/// sphere 1 in focal units (`c = 1`, viscosity 1, unit velocity or angular velocity).
struct Load {
    force: f64,
    torque: f64,
}

/// Loads on sphere 1 in one class: translation and rotation right-hand sides.
struct ClassLoads {
    trans: Load,
    rot: Load,
}

type Block = [[f64; 4]; 4];
type Rhs = [[f64; 2]; 4];

/// Which entries of the off-diagonal blocks can be non-zero (rows: conditions; columns:
/// `P1, W0, W2, Wz`).
const PATTERN: [[bool; 4]; 4] =
    [[true, true, false, false], [true, false, true, false], [false, false, false, true], [true, true, true, true]];

/// Class-independent parts of degree `n`: blocks `(L, D, U)` and right-hand side (rows:
/// `m = 0` condition, `m = 2` condition, `u_z` condition, continuity; columns: `P1, W0,
/// W2, Wz` at degrees `n - 1`, `n`, `n + 1`), with the continuity row left empty, and the
/// continuity coefficients `[unknown][degree n-1, n, n+1]` of the `e^+` parts.
fn common_blocks(g: &Geometry, n: usize) -> (Block, Block, Block, Rhs, [[f64; 3]; 4]) {
    let mut l = [[0.0; 4]; 4];
    let mut d = [[0.0; 4]; 4];
    let mut u = [[0.0; 4]; 4];
    let mut r = [[0.0; 2]; 4];
    let nf = n as f64;
    let (c, s) = (g.ch, g.sh);
    let sq2 = std::f64::consts::SQRT_2;
    let i2m1 = 1.0 / (2.0 * nf - 1.0);
    let i2p3 = 1.0 / (2.0 * nf + 3.0);
    let e_nm1 = g.e(n as i64 - 1);
    // beta_n = (1 - e^(-2 alpha))/(2n+3) + 4/((2n-1)(2n+3)): e_(n-1)/(2n-1) - e_(n+1)/(2n+3)
    // = e_(n-1) beta_n without cancellation
    let beta = g.one_m_t2 * i2p3 + 4.0 * i2m1 * i2p3;
    // row 0: m = 0 part of u_x + i u_y, projected on P_n
    l[0][P] = -0.25 * (nf - 1.0) * nf * i2m1;
    l[0][W0] = -nf * i2m1;
    d[0][W0] = c;
    u[0][P] = 0.25 * (nf + 1.0) * (nf + 2.0) * i2p3;
    u[0][W0] = -(nf + 1.0) * i2p3;
    r[0][0] = -0.5 * sq2 * e_nm1 * beta;
    r[0][1] = sq2 / s * (s * s * g.e(n as i64) + 0.5 * c * e_nm1 * beta);
    if n >= 2 {
        // row 1: m = 2 part, projected on P_n^2
        l[1][P] = 0.25 * i2m1;
        l[1][W2] = -(nf - 2.0) * i2m1;
        d[1][W2] = c;
        u[1][P] = -0.25 * i2p3;
        u[1][W2] = -(nf + 3.0) * i2p3;
    } else {
        d[1][W2] = 1.0; // W2_0 = W2_1 = 0
    }
    let mut coef = [[0.0; 3]; 4];
    if n >= 1 {
        // row 2: u_z, projected on P_n^1
        d[2][P] = 0.5 * s;
        d[2][WZ] = c;
        l[2][WZ] = -(nf - 1.0) * i2m1;
        u[2][WZ] = -(nf + 2.0) * i2p3;
        r[2][1] = -sq2 * e_nm1 * beta;
        // continuity: coefficient of F^(1,+)_n
        coef = [
            [-(nf - 1.0) / 4.0, 1.25, (nf + 2.0) / 4.0],
            [-0.5, 1.0, -0.5],
            [(nf - 2.0) * (nf - 1.0) / 2.0, -(nf + 2.0) * (nf - 1.0), (nf + 3.0) * (nf + 2.0) / 2.0],
            [-(nf - 1.0) / 2.0, nf + 0.5, -(nf + 2.0) / 2.0],
        ];
        if n == 1 {
            // degree-0 P1, Wz and degree-0, 1 W2 do not exist
            coef[P][0] = 0.0;
            coef[WZ][0] = 0.0;
            coef[W2] = [0.0, 0.0, coef[W2][2]];
        }
    } else {
        d[2][WZ] = 1.0; // Wz_0 = 0
        d[3][P] = 1.0; // P1_0 = 0
    }
    if n == 1 {
        l[0][P] = 0.0;
        l[2][WZ] = 0.0;
    }
    (l, d, u, r, coef)
}

/// One eliminated degree: `[G_n | y_n]`, 4 rows, columns `0..4` for `G`, `4..6` for `y`.
type Elim = [[f64; 6]; 4];

/// Solve `D X = B` in place (`B` becomes `X`) for two independent 4 x 4 systems with six
/// right-hand sides each, by Gaussian elimination with partial pivoting; the two systems
/// are processed in the same loops so that their dependency chains overlap. `false` if a
/// pivot is zero or not finite.
fn solve_pair(d: &mut [Block; 2], b: &mut [Elim; 2]) -> bool {
    for k in 0..4 {
        for c in 0..2 {
            let (m, x) = (&mut d[c], &mut b[c]);
            let mut p = k;
            let mut best = m[k][k].abs();
            for (i, row) in m.iter().enumerate().skip(k + 1) {
                let v = row[k].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            if p != k {
                m.swap(k, p);
                x.swap(k, p);
            }
            let inv = 1.0 / m[k][k];
            let (prow, pb) = (m[k], x[k]);
            for i in k + 1..4 {
                let f = m[i][k] * inv;
                for j in k + 1..4 {
                    m[i][j] -= f * prow[j];
                }
                for (xij, pbj) in x[i].iter_mut().zip(pb.iter()) {
                    *xij -= f * pbj;
                }
            }
            m[k][k] = inv;
        }
    }
    for c in 0..2 {
        let (m, x) = (&d[c], &mut b[c]);
        for i in (0..4).rev() {
            for j in i + 1..4 {
                let (f, xj) = (m[i][j], x[j]);
                for (xi, xjc) in x[i].iter_mut().zip(xj.iter()) {
                    *xi -= f * xjc;
                }
            }
            let p = m[i][i];
            for xi in x[i].iter_mut() {
                *xi *= p;
            }
        }
    }
    true
}

/// Running value of the load functionals `sum_k c_k . x_k` (`k <= n`) during the forward
/// elimination, kept as `s0 + s1 . x_(n+1)` (the eliminated unknowns are affine in the
/// next one: `x_n = y_n - G_n x_(n+1)`), so that no block needs to be stored for a back
/// substitution. Functionals: `sum n(n+1) p_n`, `sum (2n+1) w0_n`, `sum n(n+1) wz_n`;
/// `s0` per right-hand side.
#[derive(Clone, Copy)]
struct Functionals {
    s0: [[f64; 2]; 3],
    s1: [[f64; 4]; 3],
}

impl Functionals {
    /// Take in degree `n` with weights `w[j]` on unknown `UNK[j]` and the eliminated block.
    fn step(&mut self, w: [f64; 3], e: &Elim) {
        const UNK: [usize; 3] = [P, W0, WZ];
        for j in 0..3 {
            let mut v = self.s1[j];
            v[UNK[j]] += w[j];
            for c in 0..2 {
                self.s0[j][c] += v[0] * e[0][4 + c] + v[1] * e[1][4 + c] + v[2] * e[2][4 + c] + v[3] * e[3][4 + c];
            }
            for k in 0..4 {
                self.s1[j][k] = -(v[0] * e[0][k] + v[1] * e[1][k] + v[2] * e[2][k] + v[3] * e[3][k]);
            }
        }
    }
}

/// Solve both symmetry classes with degrees `0..=terms` (block elimination, the load
/// functionals accumulated on the way) and return their loads, `[EVEN, ODD]`.
fn solve(g: &Geometry, terms: usize) -> Result<[ClassLoads; 2], HydroError> {
    let nb = terms + 1;
    let mut prev: [Elim; 2] = [[[0.0; 6]; 4]; 2];
    let mut acc = [Functionals { s0: [[0.0; 2]; 3], s1: [[0.0; 4]; 3] }; 2];
    let mut dd = [[[0.0; 4]; 4]; 2];
    let mut bb: [Elim; 2] = [[[0.0; 6]; 4]; 2];
    for n in 0..nb {
        let (l0, d0, mut u0, r0, coef) = common_blocks(g, n);
        if n + 1 == nb {
            u0 = [[0.0; 4]; 4];
        }
        for class in [EVEN, ODD] {
            let (mut l, d, mut u, mut r) = (l0, &mut dd[class], u0, r0);
            *d = d0;
            if n >= 1 {
                // continuity row times 2 e^((n+1/2) alpha); the e^+ coefficient of unknown k
                // at degree m is value / (2 g_k((m+1/2) alpha))
                for k in 0..4 {
                    l[3][k] = coef[k][0] * g.ep * g.inv_scaled_g(class, k, n - 1);
                    d[3][k] = coef[k][1] * g.inv_scaled_g(class, k, n);
                    if n + 1 < nb {
                        u[3][k] = coef[k][2] * g.em * g.inv_scaled_g(class, k, n + 1);
                    }
                }
                // D' = D - L G_(n-1), r' = r - L y_(n-1)
                let pv = &prev[class];
                for i in 0..4 {
                    for k in 0..4 {
                        if PATTERN[i][k] {
                            let lik = l[i][k];
                            for j in 0..4 {
                                d[i][j] -= lik * pv[k][j];
                            }
                            r[i][0] -= lik * pv[k][4];
                            r[i][1] -= lik * pv[k][5];
                        }
                    }
                }
            }
            for i in 0..4 {
                bb[class][i][..4].copy_from_slice(&u[i]);
                bb[class][i][4..].copy_from_slice(&r[i]);
            }
        }
        if !solve_pair(&mut dd, &mut bb) {
            return Err(HydroError::Breakdown(format!(
                "singular block at degree {n} in the transverse two-sphere solve"
            )));
        }
        // load weights: the e^+ coefficient of unknown k is value e_n / (2 g e^-x)
        let nf = n as f64;
        let half = 0.5 * g.e(n as i64);
        let nn1 = nf * (nf + 1.0);
        for class in [EVEN, ODD] {
            let w = [
                nn1 * half * g.inv_scaled_g(class, P, n),
                (2.0 * nf + 1.0) * half * g.inv_scaled_g(class, W0, n),
                nn1 * half * g.inv_scaled_g(class, WZ, n),
            ];
            acc[class].step(w, &bb[class]);
        }
        prev = bb;
    }
    let k = 4.0 * std::f64::consts::PI * std::f64::consts::SQRT_2;
    let coth = g.ch / g.sh;
    let mut out = [EVEN, ODD].map(|class| {
        let [f, w0, wz] = acc[class].s0;
        let load = |c: usize| {
            let force = k * f[c];
            Load { force, torque: k * (w0[c] - wz[c]) - coth * force }
        };
        ClassLoads { trans: load(0), rot: load(1) }
    });
    for loads in &mut out {
        if ![loads.trans.force, loads.trans.torque, loads.rot.force, loads.rot.torque].iter().all(|v| v.is_finite()) {
            return Err(HydroError::Breakdown(format!(
                "non-finite loads in the transverse two-sphere solve (alpha = {})",
                g.alpha
            )));
        }
    }
    Ok(out)
}
