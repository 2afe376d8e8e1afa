//! Two equal spheres: the multipole mobility against Stimson and Jeffery's exact series
//! (Proc. R. Soc. A 111, 110, 1926) for motion along the line of centres, and against
//! published far-field expansions and the solver's own convergence in `L` for motion
//! across it.

use faer::Mat;
use faer::linalg::solvers::DenseSolveCore;
use fibresweep::hydro::Mobility;
use fibresweep::hydro::multipole::{MAX_ORDER, Multipole};

/// Stimson-Jeffery drag factor `lambda` (drag = 6 pi eta a U lambda on each sphere) for two
/// equal spheres translating with equal velocities along their line of centres, centre
/// distance `r` in sphere radii... here `r_over_a`. Series of Stimson and Jeffery (1926),
/// eq. (37), as written in Happel and Brenner, Low Reynolds Number Hydrodynamics, 1965,
/// eq. (6-3.51), with `cosh(alpha) = r / (2a)`; the bracket is rewritten as
/// `1 - R_n = [2 - 2 e^{-(2n+1)alpha} + (2n+1) sinh 2alpha + (2n+1)^2 sinh^2 alpha]
///  / [2 sinh (2n+1)alpha + (2n+1) sinh 2alpha]` to avoid cancellation.
fn stimson_jeffery(r_over_a: f64) -> f64 {
    let al = (r_over_a / 2.0).acosh();
    let (s1, s2) = (al.sinh(), (2.0 * al).sinh());
    let mut sum = 0.0;
    for n in 1..200000usize {
        let k = (2 * n + 1) as f64;
        if k * al > 700.0 {
            break;
        }
        let num = 2.0 - 2.0 * (-k * al).exp() + k * s2 + k * k * s1 * s1;
        let den = 2.0 * (k * al).sinh() + k * s2;
        let nf = n as f64;
        let term = nf * (nf + 1.0) / ((2.0 * nf - 1.0) * (2.0 * nf + 3.0)) * num / den;
        sum += term;
        if term.abs() < 1e-18 * sum.abs() {
            break;
        }
    }
    4.0 / 3.0 * s1 * sum
}

fn mob2(order: usize, lub: bool, r: f64, dir: [f64; 3]) -> Mat<f64> {
    let x = [0.0, 0.0, 0.0, r * dir[0], r * dir[1], r * dir[2]];
    let mut m = Multipole::new(order, lub).unwrap();
    let mut out = Mat::zeros(0, 0);
    m.translational(&x, &mut out).unwrap();
    out
}

#[test]
fn stimson_jeffery_series_limits() {
    // Far field: lambda = 1 / (1 + 3a/(2r) - a^3/r^3 + O(r^-4)) (method of reflections).
    let s = 200.0;
    let lam = stimson_jeffery(s);
    let far = 1.0 / (1.0 + 1.5 / s - 1.0 / s.powi(3));
    assert!((lam - far).abs() < 1e-8, "{lam} {far}");
    // Touching limit 0.645 (Stimson and Jeffery 1926).
    let lam0 = stimson_jeffery(2.0 + 1e-6);
    assert!((lam0 - 0.645).abs() < 1e-3, "{lam0}");
}

#[test]
fn along_line_of_centres_vs_stimson_jeffery() {
    for &r in &[1.01f64, 1.05, 1.2, 1.5, 2.0, 3.0, 5.0] {
        let lam = stimson_jeffery(2.0 * r);
        let exact = 1.0 / (3.0 * lam);
        let mut line = format!("r = {r:5.2}: ");
        let mut prev = f64::INFINITY;
        for order in 1..=MAX_ORDER {
            let m = mob2(order, false, r, [0.0, 0.0, 1.0]);
            let u = m[(2, 2)] + m[(2, 5)];
            let err = (u - exact).abs() / exact;
            line += &format!(" L{order}:{err:.1e}");
            if order >= 2 {
                assert!(err <= prev * 1.0001 + 1e-14, "error did not fall at r={r}, L={order}");
            }
            prev = err;
        }
        println!("{line}");
    }
}

/// Torque-free translational mobility (6 x 6, spheres 1 and 2) from a 12 x 12 friction in
/// the (F1, T1, F2, T2) vs (U1, W1, U2, W2) convention: invert, take the U/F block.
fn torque_free_from_friction(z: &[[f64; 12]; 12]) -> [[f64; 6]; 6] {
    let mut m = Mat::<f64>::zeros(12, 12);
    for i in 0..12 {
        for j in 0..12 {
            m[(i, j)] = z[i][j];
        }
    }
    let inv = m.partial_piv_lu().inverse();
    let idx = [0, 1, 2, 6, 7, 8];
    let mut out = [[0.0; 6]; 6];
    for (a, &i) in idx.iter().enumerate() {
        for (b, &j) in idx.iter().enumerate() {
            out[a][b] = inv[(i, j)];
        }
    }
    out
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Motion across the line of centres, with the pair axis along a generic direction (so the
/// rotation to the pair frame is exercised): the solver at increasing `L` against the exact
/// two-sphere resistance functions of `hydro::lubrication` (Jeffrey and Onishi 1984 series
/// plus bispherical solutions: an independent method), both for the sedimentation velocity
/// perpendicular to the axis and for the whole torque-free translational mobility.
#[test]
fn across_line_of_centres_vs_exact_two_sphere_functions() {
    let e = unit([0.3, -0.8, 0.52]);
    // A force direction perpendicular to e.
    let f = unit([0.8, 0.3, 0.0]);
    let fp = {
        let d = f[0] * e[0] + f[1] * e[1] + f[2] * e[2];
        unit([f[0] - d * e[0], f[1] - d * e[1], f[2] - d * e[2]])
    };
    for &r in &[1.05f64, 1.2, 1.5, 2.0, 3.0, 5.0] {
        let rv = [r * e[0], r * e[1], r * e[2]];
        let z = fibresweep::hydro::lubrication::pair_friction(rv).unwrap();
        let ex = torque_free_from_friction(&z);
        // Exact settling velocity of sphere 1 along fp when both carry force fp.
        let proj = |m: &dyn Fn(usize, usize) -> f64| -> f64 {
            let mut s = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    s += fp[i] * (m(i, j) + m(i, 3 + j)) * fp[j];
                }
            }
            s
        };
        let u_ex = proj(&|i, j| ex[i][j]);
        let mut line = format!("r = {r:4.2}: ");
        let mut errs = Vec::new();
        for order in 1..=MAX_ORDER {
            let m = mob2(order, false, r, e);
            let u = proj(&|i, j| m[(i, j)]);
            let err = (u - u_ex).abs() / u_ex.abs();
            // Whole 6 x 6 block, max-norm relative to the self mobility 1/3.
            let mut emax = 0.0f64;
            for i in 0..6 {
                for j in 0..6 {
                    emax = emax.max((m[(i, j)] - ex[i][j]).abs() * 3.0);
                }
            }
            line += &format!(" L{order}:{err:.1e}/{emax:.1e}");
            errs.push(emax);
        }
        println!("{line}");
        // Error falls with L (allowing a plateau at the accuracy of the exact functions).
        for w in errs.windows(2) {
            assert!(w[1] <= w[0] * 1.05 + 1e-12, "r={r}: {errs:?}");
        }
        let want = match r {
            r if r >= 3.0 => 1e-12,
            r if r >= 2.0 => 1e-11,
            r if r >= 1.5 => 1e-8,
            _ => 1.0,
        };
        assert!(*errs.last().unwrap() < want, "r={r}: {errs:?}");
    }
}

/// With the lubrication correction an isolated pair gets the exact two-sphere friction for
/// every `L`, so the sedimentation velocities along and across the line of centres match
/// Stimson-Jeffery and the exact transverse functions to 1e-6 at every gap from 1e-4 d
/// to 10 d.
#[test]
fn lubricated_pair_matches_exact_at_every_gap() {
    let e = unit([0.3, -0.8, 0.52]);
    let fp = unit([0.8, 0.3, -(0.8 * 0.3 - 0.3 * 0.8) / 0.52]);
    let dot = fp[0] * e[0] + fp[1] * e[1] + fp[2] * e[2];
    let fp = unit([fp[0] - dot * e[0], fp[1] - dot * e[1], fp[2] - dot * e[2]]);
    for &gap in &[1e-4f64, 1e-3, 1e-2, 2e-2, 0.1, 0.5, 1.0, 3.0, 9.0] {
        let r = 1.0 + gap;
        let rv = [r * e[0], r * e[1], r * e[2]];
        let ex = torque_free_from_friction(&fibresweep::hydro::lubrication::pair_friction(rv).unwrap());
        let u_along = 1.0 / (3.0 * stimson_jeffery(2.0 * r));
        let mut u_across = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                u_across += fp[i] * (ex[i][j] + ex[i][3 + j]) * fp[j];
            }
        }
        for order in [1usize, 2, 3, 4, 6, 8] {
            let m = mob2(order, true, r, e);
            let mut ua = 0.0;
            let mut uc = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    ua += e[i] * (m[(i, j)] + m[(i, 3 + j)]) * e[j];
                    uc += fp[i] * (m[(i, j)] + m[(i, 3 + j)]) * fp[j];
                }
            }
            let ea = (ua - u_along).abs() / u_along;
            let ec = (uc - u_across).abs() / u_across;
            assert!(ea < 1e-6 && ec < 1e-6, "gap {gap}, L {order}: along {ea:.2e}, across {ec:.2e}");
        }
    }
}

/// Drag factor `lambda_perp` of two equal spheres settling side by side (equal forces
/// across the line of centres, torque free): with the mirror symmetry they translate
/// equally and counter-rotate, and eliminating the rotation from the Jeffrey-Onishi
/// resistance relations (F = 6 pi eta a lambda_perp U) gives
/// `lambda_perp = (Y11A + Y12A) - (Y11B + Y12B)^2 / (3 (Y11C - Y12C))`
/// (the sign convention of `Y^B` drops out in the square). Far apart the settling speed
/// `1/lambda_perp` tends to the Rotne-Prager value `1 + 3/(4 s) + 1/(2 s^3) + O(s^-4)`.
fn lambda_perp(y: [f64; 6]) -> f64 {
    let [y11a, y12a, y11b, y12b, y11c, y12c] = y;
    (y11a + y12a) - (y11b + y12b).powi(2) / (3.0 * (y11c - y12c))
}

/// Settling across the line of centres with lubrication, against an exact reference that
/// shares no code with the functions the solver used at that gap: the lubrication
/// correction takes the transverse functions from the bispherical solution below a gap of
/// 1e-2 d and from the Jeffrey-Onishi series above, so the reference takes them from the
/// series below 1e-2 d (good to 3e-9 there, `hydro::lubrication` docs) and from the
/// bispherical solution from 1e-2 d to 2 d. The velocity `1/(3 lambda_perp)` (v_b) must
/// match to 1e-6 for every L; the reference itself is checked against the far field.
#[test]
fn settling_across_the_line_of_centres_vs_the_other_exact_method() {
    use fibresweep::hydro::lubrication::{exact_series_y, transverse_y};
    let e = unit([0.3, -0.8, 0.52]);
    let fp = {
        let f = unit([0.8, 0.3, 0.0]);
        let d = f[0] * e[0] + f[1] * e[1] + f[2] * e[2];
        unit([f[0] - d * e[0], f[1] - d * e[1], f[2] - d * e[2]])
    };
    // Far field of the reference (s = 2 r / d = 6, gap 2 d): the Rotne-Prager speed-up to
    // O(s^-4).
    let y = transverse_y(4.0).unwrap();
    let lam = lambda_perp([y.y11a, y.y12a, y.y11b, y.y12b, y.y11c, y.y12c]);
    let rp = 1.0 + 3.0 / 24.0 + 1.0 / (2.0 * 216.0);
    assert!((1.0 / lam - rp).abs() < 1.0 / 1296.0, "1/lambda_perp(s = 6) = {}, RP {rp}", 1.0 / lam);
    for &gap in &[1e-4f64, 3e-4, 1e-3, 3e-3, 9e-3, 1e-2, 2e-2, 0.1, 0.5, 1.0, 2.0] {
        let s = 2.0 * (1.0 + gap);
        let y = if gap < 1e-2 {
            let r = exact_series_y(s).unwrap();
            [r.y11a, r.y12a, r.y11b, r.y12b, r.y11c, r.y12c]
        } else {
            let r = transverse_y(s - 2.0).unwrap();
            [r.y11a, r.y12a, r.y11b, r.y12b, r.y11c, r.y12c]
        };
        let u_ref = 1.0 / (3.0 * lambda_perp(y));
        let r = 1.0 + gap;
        let mut line = format!("gap {gap:.0e}: u_ref {u_ref:.12}");
        for order in [1usize, 2, 3, 4, 6, 8] {
            let m = mob2(order, true, r, e);
            let mut u = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    u += fp[i] * (m[(i, j)] + m[(i, 3 + j)]) * fp[j];
                }
            }
            let err = (u - u_ref).abs() / u_ref;
            line += &format!(" L{order}:{err:.1e}");
            assert!(err < 1e-6, "gap {gap}, L {order}: relative error {err:.2e} (u {u}, reference {u_ref})");
        }
        println!("{line}");
    }
}
