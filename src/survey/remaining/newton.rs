//! Newton's method on the three hyperparameters, from a point near the maximum: how a
//! calibration draw's fit starts from the site's central fit. Derivatives are the
//! caller's (exact ones, [`super::jet`]; central differences in the tests); a step that
//! does not raise the objective is halved; a Hessian that is not negative definite, or
//! no convergence in a few steps, gives up (the caller then falls back to Nelder–Mead).

/// A point of the three parameters (for the density fit, `[logit π, ln α, ln μ]`).
pub(super) type Theta = [f64; 3];

/// Finite-difference step on the unconstrained scale.
#[cfg(test)]
const H: f64 = 1e-3;

/// Newton steps before giving up.
const MAX_STEPS: usize = 40;

/// Converged when the step's largest coordinate is below this.
const TOLERANCE: f64 = 1e-7;

/// The gradient and Hessian of `f` at `x` (where `f(x) = fx`), by central differences:
/// 18 evaluations.
#[cfg(test)]
#[allow(clippy::needless_range_loop)] // i and j index the Hessian's rows and columns alike
fn derivatives(f: &dyn Fn(&Theta) -> f64, x: &Theta, fx: f64) -> ([f64; 3], [[f64; 3]; 3]) {
    let at = |d: &[(usize, f64)]| {
        let mut y = *x;
        for &(i, s) in d {
            y[i] += s;
        }
        f(&y)
    };
    let mut g = [0.0; 3];
    let mut hess = [[0.0; 3]; 3];
    for i in 0..3 {
        let (up, down) = (at(&[(i, H)]), at(&[(i, -H)]));
        g[i] = (up - down) / (2.0 * H);
        hess[i][i] = (up - 2.0 * fx + down) / (H * H);
        for j in 0..i {
            let v = (at(&[(i, H), (j, H)]) - at(&[(i, H), (j, -H)]) - at(&[(i, -H), (j, H)])
                + at(&[(i, -H), (j, -H)]))
                / (4.0 * H * H);
            hess[i][j] = v;
            hess[j][i] = v;
        }
    }
    (g, hess)
}

/// `−H⁻¹ g` by the Cholesky factorisation of `−H`, or `None` when `−H` is not positive
/// definite.
fn solve(g: &[f64; 3], hess: &[[f64; 3]; 3]) -> Option<Theta> {
    let l = cholesky_neg(hess)?;
    // Solve (−H) d = g: L y = g, Lᵀ d = y.
    let mut y = [0.0; 3];
    for i in 0..3 {
        y[i] = (g[i] - (0..i).map(|k| l[i][k] * y[k]).sum::<f64>()) / l[i][i];
    }
    let mut d = [0.0; 3];
    for i in (0..3).rev() {
        d[i] = (y[i] - (i + 1..3).map(|k| l[k][i] * d[k]).sum::<f64>()) / l[i][i];
    }
    d.iter().all(|v| v.is_finite()).then_some(d)
}

/// L of `−H = L Lᵀ` (lower triangular), or `None` when `−H` is not positive definite.
fn cholesky_neg(hess: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            let v = -hess[i][j] - sum;
            if i == j {
                // Not positive, or not a number.
                if v.is_nan() || v <= 0.0 {
                    return None;
                }
                l[i][i] = v.sqrt();
            } else {
                l[i][j] = v / l[j][j];
            }
        }
    }
    Some(l)
}

/// The Newton step `−H⁻¹ g`; where the function is not concave (`−H` not positive
/// definite, as along a plateau of the shape α), the step of `H − τI` with the least
/// shift τ (doubled from a thousandth of the largest curvature) that makes it so: a step
/// between Newton's and the gradient's (Levenberg–Marquardt).
fn step(g: &[f64; 3], hess: &[[f64; 3]; 3]) -> Option<Theta> {
    if let Some(d) = solve(g, hess) {
        return Some(d);
    }
    let scale = (0..3).map(|i| hess[i][i].abs()).fold(1e-12, f64::max);
    let mut tau = 1e-3 * scale;
    for _ in 0..60 {
        let mut shifted = *hess;
        for (i, row) in shifted.iter_mut().enumerate() {
            row[i] -= tau;
        }
        if let Some(d) = solve(g, &shifted) {
            return Some(d);
        }
        tau *= 2.0;
    }
    None
}

/// An objective's value, gradient and Hessian at a point.
pub(super) type Evaluation = (f64, [f64; 3], [[f64; 3]; 3]);

/// The maximum of `f` by Newton's method from `start`, derivatives by central
/// differences, or `None` when it does not converge (no step that rises, or more than
/// [`MAX_STEPS`] steps). The tests' reference for [`newton_max_with`].
#[cfg(test)]
pub(super) fn newton_max(f: &dyn Fn(&Theta) -> f64, start: Theta) -> Option<Theta> {
    newton_max_with(
        &|x: &Theta| {
            let fx = f(x);
            let (g, h) = derivatives(f, x, fx);
            (fx, g, h)
        },
        start,
    )
    .map(|(x, _)| x)
}

/// As [`newton_max`], with the value and derivatives `e` gives in one pass (exact ones,
/// where they are known): each step's point is evaluated once, its derivatives ready for
/// the next step. The maximum comes with its evaluation.
pub(super) fn newton_max_with(
    e: &dyn Fn(&Theta) -> Evaluation,
    start: Theta,
) -> Option<(Theta, Evaluation)> {
    let mut x = start;
    let mut at = e(&x);
    if !at.0.is_finite() {
        return None;
    }
    for _ in 0..MAX_STEPS {
        let d = step(&at.1, &at.2)?;
        let (y, next, moved) = rise(e, &x, at.0, &d)?;
        (x, at) = (y, next);
        if moved < TOLERANCE {
            return Some((x, at));
        }
    }
    None
}

/// Whether `x` is a maximum by the evaluation `at` there: the objective concave (`−H`
/// positive definite) and the full Newton step from it below [`MAX_STEP_AT_MAXIMUM`] in
/// every coordinate. [`newton_max_with`] stops on a step that its line search may have
/// halved; a start far off (a coarse grid's point) is checked with this before it is
/// taken for the fit.
pub(super) fn is_maximum(at: &Evaluation) -> bool {
    at.0.is_finite()
        && solve(&at.1, &at.2).is_some_and(|d| d.iter().all(|v| v.abs() < MAX_STEP_AT_MAXIMUM))
}

/// The largest full Newton step, in any coordinate, at a point taken for a maximum.
const MAX_STEP_AT_MAXIMUM: f64 = 1e-5;

/// Along `d` from `x` (value `fx` there), halving until the objective does not fall by
/// more than rounding: the point, its evaluation and the step's largest coordinate.
fn rise(
    e: &dyn Fn(&Theta) -> Evaluation,
    x: &Theta,
    fx: f64,
    d: &Theta,
) -> Option<(Theta, Evaluation, f64)> {
    let mut scale = 1.0;
    while scale >= 1e-4 {
        let y = [
            x[0] + scale * d[0],
            x[1] + scale * d[1],
            x[2] + scale * d[2],
        ];
        let at = e(&y);
        let fy = at.0;
        // Near the maximum the rise is below rounding: accept a step that does not fall
        // by more than rounding either.
        if fy >= fx - 1e-12 * fx.abs().max(1.0) {
            let moved = d.iter().map(|v| (scale * v).abs()).fold(0.0, f64::max);
            return Some((y, at, moved));
        }
        scale *= 0.5;
    }
    None
}

/// The points of the third-degree spherical–radial cubature rule for a normal of mean `x`
/// and covariance `(−H)⁻¹`, H the Hessian of `f` at `x`: `x ± √3 · L⁻ᵀ eᵢ` for
/// `−H = L Lᵀ`, six points of equal weight whose mean is `x` and covariance `(−H)⁻¹`.
/// At the maximum of a log posterior this is its Laplace approximation, so that a
/// figure averaged over the points carries the uncertainty of the maximum's place.
/// `None` where `−H` is not positive definite (no maximum there).
#[cfg(test)]
pub(super) fn laplace_points(f: &dyn Fn(&Theta) -> f64, x: &Theta) -> Option<[Theta; 6]> {
    let fx = f(x);
    if !fx.is_finite() {
        return None;
    }
    let (_, hess) = derivatives(f, x, fx);
    laplace_points_from(x, &hess)
}

/// As [`laplace_points`], from the Hessian `hess` at `x`.
pub(super) fn laplace_points_from(x: &Theta, hess: &[[f64; 3]; 3]) -> Option<[Theta; 6]> {
    let l = cholesky_neg(hess)?;
    let mut points = [*x; 6];
    for i in 0..3 {
        // Lᵀ c = eᵢ by back substitution.
        let mut c = [0.0; 3];
        for r in (0..3).rev() {
            let e = if r == i { 1.0 } else { 0.0 };
            c[r] = (e - (r + 1..3).map(|k| l[k][r] * c[k]).sum::<f64>()) / l[r][r];
        }
        for (d, v) in c.iter().enumerate() {
            points[2 * i][d] += 3f64.sqrt() * v;
            points[2 * i + 1][d] -= 3f64.sqrt() * v;
        }
    }
    points
        .iter()
        .all(|p| p.iter().all(|v| v.is_finite()))
        .then_some(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_maximum_of_a_smooth_concave_function() {
        // A concave function with correlated coordinates and a non-quadratic part.
        let f = |t: &Theta| {
            -(t[0] - 1.0).powi(2) - 2.0 * (t[1] + 0.5).powi(2) - (t[2] - 2.0).powi(2)
                + 0.5 * (t[0] - 1.0) * (t[1] + 0.5)
                - 0.1 * (t[2] - 2.0).powi(4)
        };
        let x = newton_max(&f, [0.0, 0.0, 0.0]).unwrap();
        for (got, want) in x.iter().zip([1.0, -0.5, 2.0]) {
            assert!((got - want).abs() < 1e-6, "{x:?}");
        }
    }

    #[test]
    fn climbs_out_of_a_region_where_the_function_is_not_concave() {
        // A plateau in t1 (as the likelihood's in ln α) held by a weak quadratic: convex
        // where the climb starts (t1 = −2), concave at the maximum.
        let g = |x: f64| 3.0 * x.tanh() - 0.05 * x * x;
        let f = |t: &Theta| -(t[0] - 1.0).powi(2) - (t[2] + 1.0).powi(2) + g(t[1]);
        // The maximum of g by bisection on g' = 3 sech² x − 0.1 x.
        let dg = |x: f64| 3.0 / x.cosh().powi(2) - 0.1 * x;
        let (mut lo, mut hi) = (0.0, 10.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if dg(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let x = newton_max(&f, [0.0, -2.0, 0.0]).unwrap();
        assert!((x[1] - lo).abs() < 1e-5, "{x:?} vs t1 = {lo}");
        assert!(
            (x[0] - 1.0).abs() < 1e-6 && (x[2] + 1.0).abs() < 1e-6,
            "{x:?}"
        );
    }

    #[test]
    // Matrix products read as the formulas do, by index.
    #[allow(clippy::needless_range_loop)]
    fn laplace_points_have_the_mean_and_covariance_of_the_inverse_curvature() {
        // A Gaussian log density with correlated coordinates: −½ (x − m)ᵀ A (x − m).
        let m = [0.5, -1.0, 2.0];
        let a = [[2.0, 0.6, -0.3], [0.6, 1.5, 0.2], [-0.3, 0.2, 0.8]];
        let f = |t: &Theta| {
            let d = [t[0] - m[0], t[1] - m[1], t[2] - m[2]];
            let mut q = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    q += d[i] * a[i][j] * d[j];
                }
            }
            -0.5 * q
        };
        let points = laplace_points(&f, &m).unwrap();
        // Their covariance times A is the identity (central differences are exact on a
        // quadratic but for rounding).
        let mut cov = [[0.0; 3]; 3];
        for p in &points {
            for i in 0..3 {
                for j in 0..3 {
                    cov[i][j] += (p[i] - m[i]) * (p[j] - m[j]) / 6.0;
                }
            }
        }
        for i in 0..3 {
            let mean: f64 = points.iter().map(|p| p[i]).sum::<f64>() / 6.0;
            assert!((mean - m[i]).abs() < 1e-12, "{points:?}");
            for j in 0..3 {
                let prod: f64 = (0..3).map(|k| cov[i][k] * a[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((prod - want).abs() < 1e-5, "Σ A = {cov:?} · A");
            }
        }
        // No curvature, no points.
        assert_eq!(laplace_points(&|t: &Theta| t[0] * t[0], &[0.0; 3]), None);
    }

    #[test]
    fn gives_up_where_there_is_no_maximum() {
        // Rising without end: no step ever settles.
        let f = |t: &Theta| t[0] + 0.5 * t[1] - 0.1 * t[2] * t[2];
        assert_eq!(newton_max(&f, [0.3, 0.2, 0.1]), None);
    }
}
