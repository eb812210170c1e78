//! Equivalence verdicts between two ensembles of DEM results (one metric, two codes,
//! several seeds each).
//!
//! # Why not "agree within the combined confidence interval"
//!
//! The old check called two codes in agreement when |Δ| ≤ √(c₁² + c₂²), with cᵢ the 95 %
//! confidence half-widths of the two means. That interval *grows* with the seed-to-seed
//! noise, so the noisier (or the fewer) the runs, the easier the check passes: two codes
//! that disagree by 5° pass as long as each is noisy enough. Failing to show a difference
//! is not evidence of equivalence.
//!
//! # Equivalence test with a stated margin (TOST)
//!
//! Here the caller states a margin `m > 0`: the largest difference of the metric that still
//! counts as "the same" (e.g. 1° on an angle of repose). The difference Δ = mean(a) − mean(b)
//! is tested with two one-sided tests at 5 % each (Schuirmann's TOST): H₀⁻: Δ ≤ −m and
//! H₀⁺: Δ ≥ +m are both rejected exactly when the two-sided **90 %** confidence interval
//! of Δ lies strictly inside (−m, +m). Noise widens the interval, so noise can only make
//! an equivalence claim *harder*, never easier.
//!
//! The interval uses Welch's standard error √(s_a²/n_a + s_b²/n_b) and the
//! Welch–Satterthwaite degrees of freedom
//!
//! ```text
//! ν = (s_a²/n_a + s_b²/n_b)² / [ (s_a²/n_a)²/(n_a−1) + (s_b²/n_b)²/(n_b−1) ]
//! ```
//!
//! (real, not integer; hence [`student_t_quantile`] takes a real `dof`). When both codes
//! were run over the same seeds and a seed means the same initial packing in both, the
//! per-seed differences dᵢ = aᵢ − bᵢ can be used instead ([`paired`]): se = s_d/√n,
//! ν = n − 1; a shared seed-wise offset then cancels.
//!
//! # Three outcomes (and a fourth for rows that cannot be compared)
//!
//! * [`Verdict::Equivalent`]: the 90 % CI lies strictly inside (−m, +m).
//! * [`Verdict::Different`]: the 90 % CI lies strictly above +m or strictly below −m, i.e.
//!   the codes differ by *more than the margin* (one-sided 5 % test of H₀: |Δ| ≤ m).
//! * [`Verdict::Inconclusive`]: the CI straddles ±m: more seeds are needed;
//!   [`seeds_to_decide`] estimates how many.
//! * [`Verdict::NotCompared`]: fewer than two values on a side, non-finite values, unequal
//!   lengths for a paired comparison, or a margin that is not finite and > 0.
//!
//! Note that a difference that is statistically nonzero but smaller than the margin is
//! `Equivalent` (the margin, not significance, says what matters), and that 90 % is the
//! interval of a 5 % TOST: a row whose 95 % interval is wider than the margin can still be
//! `Equivalent` if its 90 % interval fits; a row whose 90 % half-width reaches the margin
//! never can.

use crate::analysis::stats::nan_as_null;
use serde::{Deserialize, Serialize};

// ---------------------------------------------------------------------------------------
// Special functions
// ---------------------------------------------------------------------------------------

const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;

/// Stirling remainder δ(x) = lnΓ(x) − [(x − ½) ln x − x + ½ ln 2π], for x ≥ 10
/// (series truncation error < 1e-17 there).
fn stirling_delta(x: f64) -> f64 {
    // B_{2k} / (2k (2k − 1)), k = 1..8.
    const C: [f64; 8] = [
        1.0 / 12.0,
        -1.0 / 360.0,
        1.0 / 1260.0,
        -1.0 / 1680.0,
        1.0 / 1188.0,
        -691.0 / 360360.0,
        1.0 / 156.0,
        -3617.0 / 122400.0,
    ];
    let r = 1.0 / (x * x);
    let mut s = 0.0;
    for c in C.iter().rev() {
        s = s * r + c;
    }
    s / x
}

/// ln Γ(x) for x > 0: Stirling series for x ≥ 10, upward recurrence below.
fn ln_gamma(x: f64) -> f64 {
    if x >= 10.0 {
        return (x - 0.5) * x.ln() - x + LN_SQRT_2PI + stirling_delta(x);
    }
    let mut prod = 1.0;
    let mut y = x;
    while y < 10.0 {
        prod *= y;
        y += 1.0;
    }
    ln_gamma(y) - prod.ln()
}

/// ln B(a, b) without the cancellation of lnΓ(a) + lnΓ(b) − lnΓ(a + b) for large
/// arguments (the split used by R's `lbeta`).
fn ln_beta(a: f64, b: f64) -> f64 {
    let (p, q) = if a < b { (a, b) } else { (b, a) };
    let r = p / (p + q);
    if p >= 10.0 {
        let corr = stirling_delta(p) + stirling_delta(q) - stirling_delta(p + q);
        -0.5 * q.ln() + LN_SQRT_2PI + corr + (p - 0.5) * r.ln() + q * (-r).ln_1p()
    } else if q >= 10.0 {
        let corr = stirling_delta(q) - stirling_delta(p + q);
        ln_gamma(p) + corr + p - p * (p + q).ln() + (q - 0.5) * (-r).ln_1p()
    } else {
        ln_gamma(p) + ln_gamma(q) - ln_gamma(p + q)
    }
}

const CF_TINY: f64 = 1e-300;
const CF_EPS: f64 = 1e-16;
const CF_MAX_ITER: usize = 1_000_000;

/// Continued fraction of the incomplete beta function (modified Lentz), valid and fast
/// for x < (a + 1)/(a + b + 2).
fn beta_cf(a: f64, b: f64, x: f64, y: f64) -> f64 {
    let fix = |v: f64| if v.abs() < CF_TINY { CF_TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    // 1 − (a + b) x/(a + 1), written with y = 1 − x: for large a and x → 1 (Student t
    // with large dof) the direct form cancels catastrophically.
    let mut d = 1.0 / fix((1.0 - b + qab * y) / qap);
    let mut h = d;
    for m in 1..=CF_MAX_ITER {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / fix(1.0 + aa * d);
        c = fix(1.0 + aa / c);
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / fix(1.0 + aa * d);
        c = fix(1.0 + aa / c);
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < CF_EPS {
            break;
        }
    }
    h
}

/// Regularized incomplete beta I_x(a, b). `y = 1 − x` and both logarithms are passed in
/// separately so that callers can compute them without cancellation.
fn beta_reg(a: f64, b: f64, x: f64, y: f64, ln_x: f64, ln_y: f64) -> f64 {
    if ln_x == f64::NEG_INFINITY {
        return 0.0;
    }
    if ln_y == f64::NEG_INFINITY {
        return 1.0;
    }
    let front = (a * ln_x + b * ln_y - ln_beta(a, b)).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x, y) / a
    } else {
        1.0 - front * beta_cf(b, a, y, x) / b
    }
}

/// Regularized lower incomplete gamma P(a, x) and upper Q(a, x) = 1 − P, each computed
/// directly on its own side (series for x < a + 1, continued fraction above).
fn gamma_pq(a: f64, x: f64) -> (f64, f64) {
    if x <= 0.0 {
        return (0.0, 1.0);
    }
    let front = (a * x.ln() - x - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let mut ap = a;
        let mut del = 1.0 / a;
        let mut sum = del;
        for _ in 0..CF_MAX_ITER {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * CF_EPS {
                break;
            }
        }
        let p = sum * front;
        (p, 1.0 - p)
    } else {
        let fix = |v: f64| if v.abs() < CF_TINY { CF_TINY } else { v };
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / CF_TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..=CF_MAX_ITER {
            let i = i as f64;
            let an = -i * (i - a);
            b += 2.0;
            d = 1.0 / fix(an * d + b);
            c = fix(b + an / c);
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < CF_EPS {
                break;
            }
        }
        let q = front * h;
        (1.0 - q, q)
    }
}

/// Above this many degrees of freedom the t quantile is taken from the Cornish–Fisher
/// expansion around the normal quantile (four terms; truncation error O(z¹¹/dof⁵), below
/// 1e-13 relative here even at p = 1e-300). The incomplete-beta continued fraction loses
/// digits as dof grows (its terms cancel as x = ν/(ν+t²) → 1), ~1e-11 relative at 1e5.
const DOF_NORMAL_LIMIT: f64 = 1e5;

/// The distribution whose quantile is solved for: Student t with `dof`, or the standard
/// normal (`dof = ∞`). Everything is evaluated for t > 0 as the upper tail
/// S(t) = P(T > t) and the centre mass C(t) = P(0 < T ≤ t) = ½ − S(t), each computed
/// without cancellation.
#[derive(Clone, Copy)]
struct Dist {
    dof: f64,
    ln_beta: f64,
}

impl Dist {
    fn new(dof: f64) -> Self {
        let ln_beta = if dof.is_finite() {
            ln_beta(0.5 * dof, 0.5)
        } else {
            f64::NAN
        };
        Self { dof, ln_beta }
    }

    /// (S(t), C(t), density f(t)) for t > 0.
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let nu = self.dof;
        if !nu.is_finite() {
            let (p, q) = gamma_pq(0.5, 0.5 * t * t);
            let pdf = (-0.5 * t * t - LN_SQRT_2PI).exp();
            return (0.5 * q, 0.5 * p, pdf);
        }
        // x = ν/(ν + t²) = 1/(1 + r²), y = t²/(ν + t²) = 1/(1 + r⁻²) with r = t/√ν, from
        // their logs so that neither is 1 − small; r² may overflow for dof ≪ 1.
        let r = t / nu.sqrt();
        let r2 = r * r;
        let ln_x = if r2.is_finite() {
            -r2.ln_1p()
        } else {
            -2.0 * (t.ln() - 0.5 * nu.ln())
        };
        let ln_y = -(1.0 / r2).ln_1p();
        let (x, y) = (ln_x.exp(), ln_y.exp());
        let tail = 0.5 * beta_reg(0.5 * nu, 0.5, x, y, ln_x, ln_y);
        let centre = 0.5 * beta_reg(0.5, 0.5 * nu, y, x, ln_y, ln_x);
        let pdf = (0.5 * (nu + 1.0) * ln_x - 0.5 * nu.ln() - self.ln_beta).exp();
        (tail, centre, pdf)
    }
}

/// Cumulative distribution function of Student's t with real `dof > 0` (`dof = ∞` is
/// the standard normal). NaN for NaN input or `dof ≤ 0`. Relative accuracy about 1e-12
/// up to 1e4 dof and 1e-10 near 1e5, worse beyond: the continued fraction's terms cancel
/// as ν/(ν + t²) → 1 (the quantile switches to Cornish–Fisher above 1e5 dof).
pub fn student_t_cdf(t: f64, dof: f64) -> f64 {
    if t.is_nan() || dof.is_nan() || dof <= 0.0 {
        return f64::NAN;
    }
    if t == 0.0 {
        return 0.5;
    }
    if t.is_infinite() {
        return if t > 0.0 { 1.0 } else { 0.0 };
    }
    let (tail, _, _) = Dist::new(dof).eval(t.abs());
    if t > 0.0 { 1.0 - tail } else { tail }
}

/// Initial guess of the upper-tail quantile z_q of the standard normal, 0 < q ≤ ½
/// (Abramowitz & Stegun 26.2.23, |error| < 4.5e-4; only a starting point).
fn normal_tail_guess(q: f64) -> f64 {
    let t = (-2.0 * q.ln()).sqrt();
    t - (2.515517 + 0.802853 * t + 0.010328 * t * t)
        / (1.0 + 1.432788 * t + 0.189269 * t * t + 0.001308 * t * t * t)
}

/// Solve S(t) = target (`tail`) or C(t) = target (centre) for t > 0, by Newton's method
/// on g(u) = ±[ln F(eᵘ) − ln target] in u = ln t, safeguarded by a bracket that falls
/// back to bisection. In u the t tails are close to linear (power law), so Newton
/// converges in a handful of steps even for dof ≪ 1.
fn solve_positive(dist: &Dist, target: f64, tail: bool, guess: f64) -> f64 {
    let ln_target = target.ln();
    // g is increasing in u in both cases.
    let g = |u: f64| -> (f64, f64) {
        let t = u.exp();
        let (s, c, pdf) = dist.eval(t);
        if tail {
            (ln_target - s.ln(), pdf * t / s)
        } else {
            (c.ln() - ln_target, pdf * t / c)
        }
    };
    const U_MIN: f64 = -740.0;
    const U_MAX: f64 = 709.0;
    let mut u = guess.ln().clamp(U_MIN, U_MAX);
    let (g0, _) = g(u);
    if g0 == 0.0 {
        return u.exp();
    }
    // Bracket [lo, hi] with g(lo) < 0 < g(hi), widening geometrically in u.
    let (mut lo, mut hi);
    let mut step = 1.0;
    if g0 < 0.0 {
        lo = u;
        loop {
            hi = (lo + step).min(U_MAX);
            let (gh, _) = g(hi);
            if gh >= 0.0 || gh.is_nan() {
                break;
            }
            if hi >= U_MAX {
                return f64::INFINITY;
            }
            lo = hi;
            step *= 2.0;
        }
    } else {
        hi = u;
        loop {
            lo = (hi - step).max(U_MIN);
            let (gl, _) = g(lo);
            if gl <= 0.0 {
                break;
            }
            if lo <= U_MIN {
                return 0.0;
            }
            hi = lo;
            step *= 2.0;
        }
    }
    u = u.clamp(lo, hi);
    for _ in 0..300 {
        let (gu, dg) = g(u);
        if gu == 0.0 {
            break;
        }
        if gu < 0.0 {
            lo = u;
        } else {
            hi = u;
        }
        let mut next = u - gu / dg;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        let done = (next - u).abs() <= 4.0 * f64::EPSILON * u.abs().max(1.0);
        u = next;
        if done || hi - lo <= 4.0 * f64::EPSILON * u.abs().max(1.0) {
            break;
        }
    }
    u.exp()
}

/// Quantile (inverse CDF) of Student's t distribution with real `dof > 0` degrees of
/// freedom: the t with P(T ≤ t) = p. `dof = ∞` gives the standard normal quantile.
///
/// The CDF is evaluated through the regularized incomplete beta function
/// (P(|T| > t) = I_{ν/(ν+t²)}(ν/2, ½), continued fraction by modified Lentz; the centre
/// mass from the complementary function so that p near ½ keeps its digits) and inverted
/// by safeguarded Newton iteration in ln t. Above 1e5 dof the Cornish–Fisher expansion
/// about the normal quantile is used instead. Checked against scipy / mpmath for
/// 0.05 ≤ dof ≤ 1e7 and 1e-300 ≤ p ≤ 1 − 1e-3: relative error below 1e-12 up to 1e4 dof,
/// below 1e-11 between 1e4 and 1e5 (worst seen 5e-12), below 1e-13 above. A result beyond
/// the f64 range (dof ≪ 1, p → 0) is ±∞.
///
/// Returns ∓∞ for p = 0 / 1, 0 for p = ½ and NaN for p outside [0, 1], NaN p, or
/// `dof` NaN or ≤ 0.
pub fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if p.is_nan() || dof.is_nan() || dof <= 0.0 || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    if p == 0.5 {
        return 0.0;
    }
    let sign = if p > 0.5 { 1.0 } else { -1.0 };
    if dof > DOF_NORMAL_LIMIT && dof.is_finite() {
        // Abramowitz & Stegun 26.7.5 (coefficients checked against scipy: the error of
        // the truncated series falls as dof⁻⁵).
        let z = student_t_quantile(p, f64::INFINITY);
        let z2 = z * z;
        let g1 = z * (z2 + 1.0) / 4.0;
        let g2 = z * ((5.0 * z2 + 16.0) * z2 + 3.0) / 96.0;
        let g3 = z * (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) / 384.0;
        let g4 = z * ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) / 92160.0;
        return z + (g1 + (g2 + (g3 + g4 / dof) / dof) / dof) / dof;
    }
    let dist = Dist::new(dof);
    // Upper-tail probability q = min(p, 1 − p) (exact in floating point), and centre mass
    // c = |p − ½| (exact for p ≥ ¼ by Sterbenz).
    let q = if p > 0.5 { 1.0 - p } else { p };
    let t = if q < 0.25 {
        let z = normal_tail_guess(q);
        let t_normal = if dof.is_finite() {
            z + (z * z * z + z) / (4.0 * dof)
        } else {
            z
        };
        // Power-law tail S(t) ≈ ν^{ν/2 − 1} t^{−ν} / B(ν/2, ½) for large t.
        let t_heavy = if dof.is_finite() {
            dof.sqrt() * (-((q * dof).ln() + dist.ln_beta) / dof).exp()
        } else {
            f64::INFINITY
        };
        let guess = t_normal.min(t_heavy);
        let guess = if guess.is_finite() && guess > 0.0 {
            guess
        } else {
            1.0
        };
        solve_positive(&dist, q, true, guess)
    } else {
        let c = (p - 0.5).abs();
        let (_, _, pdf0) = dist.eval(f64::MIN_POSITIVE);
        let guess = c / pdf0;
        let guess = if guess.is_finite() && guess > 0.0 {
            guess
        } else {
            1e-3
        };
        solve_positive(&dist, c, false, guess)
    };
    sign * t
}

// ---------------------------------------------------------------------------------------
// Two-sample statistics
// ---------------------------------------------------------------------------------------

/// Difference of two ensemble means with its standard error and degrees of freedom,
/// from [`welch`] (independent samples) or [`paired`] (per-seed differences).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welch {
    /// mean(a) − mean(b).
    pub difference: f64,
    /// Standard error of `difference`: √(s_a²/n_a + s_b²/n_b) (Welch) or s_d/√n (paired).
    pub se: f64,
    /// Degrees of freedom: Welch–Satterthwaite (real), or n − 1 when paired.
    pub dof: f64,
    /// Number of values of a and b.
    pub n: [usize; 2],
    /// Means of a and b.
    pub mean: [f64; 2],
    /// Sample standard deviations (n − 1) of a and b.
    pub sd: [f64; 2],
    /// Whether this is a paired (per-seed difference) result.
    pub paired: bool,
}

/// Mean and sample standard deviation (n − 1), two-pass.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let ss = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
    (mean, (ss / (n - 1.0)).sqrt())
}

/// Welch–Satterthwaite degrees of freedom for variances of the mean `va = s_a²/n_a`,
/// `vb = s_b²/n_b`. When both are zero (no spread at all; the CI is then the point Δ
/// whatever ν is) it falls back to the pooled n_a + n_b − 2.
fn welch_dof(va: f64, vb: f64, na: usize, nb: usize) -> f64 {
    let s = va + vb;
    if s == 0.0 {
        return (na + nb - 2) as f64;
    }
    // Normalised so that tiny variances cannot underflow when squared.
    let (ra, rb) = (va / s, vb / s);
    1.0 / (ra * ra / (na - 1) as f64 + rb * rb / (nb - 1) as f64)
}

/// Welch's comparison of the means of two independent samples.
///
/// `None` when either sample has fewer than 2 values or any value is not finite (drop
/// failed runs before calling). If both samples have zero spread, `se = 0` and `dof`
/// falls back to `n_a + n_b − 2`; the confidence intervals are then the point Δ.
pub fn welch(a: &[f64], b: &[f64]) -> Option<Welch> {
    if a.len() < 2 || b.len() < 2 || !a.iter().chain(b).all(|x| x.is_finite()) {
        return None;
    }
    let (ma, sa) = mean_sd(a);
    let (mb, sb) = mean_sd(b);
    welch_from_stats((ma, sa, a.len()), (mb, sb, b.len()))
}

/// Paired comparison: the per-seed differences dᵢ = aᵢ − bᵢ (aᵢ and bᵢ from the same
/// seed), se = s_d/√n, dof = n − 1. `None` unless both have the same length n ≥ 2 and
/// all values are finite. `sd` holds the standard deviations of a and b themselves; the
/// spread of the differences is `se · √n`.
pub fn paired(a: &[f64], b: &[f64]) -> Option<Welch> {
    if a.len() != b.len() || a.len() < 2 || !a.iter().chain(b).all(|x| x.is_finite()) {
        return None;
    }
    let n = a.len();
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let (md, sd_d) = mean_sd(&d);
    let (ma, sa) = mean_sd(a);
    let (mb, sb) = mean_sd(b);
    Some(Welch {
        difference: md,
        se: sd_d / (n as f64).sqrt(),
        dof: (n - 1) as f64,
        n: [n, n],
        mean: [ma, mb],
        sd: [sa, sb],
        paired: true,
    })
}

/// One ensemble against a fixed value (a published number with no spread of its own,
/// e.g. Table 3's angles): Δ = mean(a) − value, se = s_a/√n_a, dof = n_a − 1 — Welch's
/// interval with a second side of zero variance. `n` is `[n_a, 0]`. `None` unless
/// n_a ≥ 2 and everything is finite.
pub fn one_sample(a: (f64, f64, usize), value: f64) -> Option<Welch> {
    let (ma, sa, na) = a;
    if na < 2 || ![ma, sa, value].iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(Welch {
        difference: ma - value,
        se: sa / (na as f64).sqrt(),
        dof: (na - 1) as f64,
        n: [na, 0],
        mean: [ma, value],
        sd: [sa, 0.0],
        paired: false,
    })
}

impl Welch {
    /// Half-width of the two-sided confidence interval at `level` (e.g. 0.90, 0.95):
    /// t((1 + level)/2, dof) · se. NaN unless 0 < level < 1; 0 when se = 0.
    pub fn half_width(&self, level: f64) -> f64 {
        if !(level > 0.0 && level < 1.0) {
            return f64::NAN;
        }
        if self.se == 0.0 {
            return 0.0;
        }
        student_t_quantile(0.5 * (1.0 + level), self.dof) * self.se
    }

    /// Two-sided confidence interval [lo, hi] of `difference` at `level`.
    pub fn ci(&self, level: f64) -> [f64; 2] {
        let h = self.half_width(level);
        [self.difference - h, self.difference + h]
    }

    /// The same comparison as if each engine had been run over `n` seeds, with the
    /// measured means and standard deviations held fixed (for paired results: the
    /// measured spread of the per-seed differences). Used by [`seeds_to_decide`].
    pub fn projected(&self, n: usize) -> Welch {
        if self.paired {
            let nf = n as f64;
            let sd_d = self.se * (self.n[0] as f64).sqrt();
            return Welch {
                se: sd_d / nf.sqrt(),
                dof: nf - 1.0,
                n: [n, n],
                ..*self
            };
        }
        self.with_counts([n, n])
    }

    /// Unpaired: the same means and standard deviations over seed counts `ns`.
    fn with_counts(&self, ns: [usize; 2]) -> Welch {
        let (va, vb) = (
            self.sd[0].powi(2) / ns[0] as f64,
            self.sd[1].powi(2) / ns[1] as f64,
        );
        Welch {
            se: (va + vb).sqrt(),
            dof: welch_dof(va, vb, ns[0], ns[1]),
            n: ns,
            ..*self
        }
    }

    /// The same comparison with side `side` (0: a, 1: b) run over `n` seeds and the
    /// other side as measured (a stored reference is fixed; a live ensemble is not).
    /// Paired results have no such projection: both sides share the seeds, so this is
    /// [`Welch::projected`].
    pub fn projected_side(&self, side: usize, n: usize) -> Welch {
        if self.paired {
            return self.projected(n);
        }
        let mut ns = self.n;
        ns[side.min(1)] = n;
        self.with_counts(ns)
    }
}

// ---------------------------------------------------------------------------------------
// Verdicts
// ---------------------------------------------------------------------------------------

/// Outcome of an equivalence comparison; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// 90 % CI of the difference strictly inside (−margin, +margin).
    Equivalent,
    /// 90 % CI strictly above +margin or strictly below −margin.
    Different,
    /// 90 % CI overlaps a margin boundary: more seeds are needed.
    Inconclusive,
    /// Too few values, non-finite values, or an invalid margin.
    NotCompared,
}

impl Verdict {
    /// The serde spelling: `equivalent`, `different`, `inconclusive`, `not-compared`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Equivalent => "equivalent",
            Verdict::Different => "different",
            Verdict::Inconclusive => "inconclusive",
            Verdict::NotCompared => "not-compared",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

fn margin_ok(margin: f64) -> bool {
    margin.is_finite() && margin > 0.0
}

/// Equivalence verdict for the difference in `w` at equivalence margin `margin` (same
/// unit as the metric), from its 90 % confidence interval [lo, hi] (TOST at 5 %):
/// `Equivalent` if −margin < lo and hi < +margin; `Different` if lo > +margin or
/// hi < −margin; otherwise `Inconclusive` (an interval touching ±margin is inconclusive).
///
/// A margin that is not finite and > 0 is a caller error that this function reports as
/// [`Verdict::NotCompared`] rather than a panic, so that one bad row cannot stop a report;
/// so is a non-finite interval.
pub fn decide(w: &Welch, margin: f64) -> Verdict {
    if !margin_ok(margin) {
        return Verdict::NotCompared;
    }
    let [lo, hi] = w.ci(0.90);
    if !(lo.is_finite() && hi.is_finite()) {
        return Verdict::NotCompared;
    }
    if lo > -margin && hi < margin {
        Verdict::Equivalent
    } else if lo > margin || hi < -margin {
        Verdict::Different
    } else {
        Verdict::Inconclusive
    }
}

/// Planning estimate for an inconclusive row: the smallest equal seed count n per engine,
/// max(n_a, n_b) ≤ n ≤ `max`, at which the 90 % CI would lie entirely inside or entirely
/// outside ±margin, *if the measured difference and standard deviations stayed as they
/// are* (the Welch–Satterthwaite dof is recomputed for n; paired: dof = n − 1). New runs
/// will move both, so this is an estimate of the effort, not a promise of the outcome.
///
/// Deciding needs the 90 % half-width h(n) below the distance ||Δ| − margin|; h(n)
/// decreases with n, so the smallest n is found by bisection. `None` when that is not
/// reached by `max` (in particular when Δ sits exactly on ±margin), for an invalid
/// margin, or when `max` is below the current seed count. A row that already decides
/// with max(n_a, n_b) seeds each returns that count.
pub fn seeds_to_decide(w: &Welch, margin: f64, max: usize) -> Option<usize> {
    if !(margin_ok(margin) && w.difference.is_finite() && w.se.is_finite()) {
        return None;
    }
    smallest_deciding(w.n[0].max(w.n[1]), max, |n| w.projected(n), margin)
}

/// Like [`seeds_to_decide`], but only side `side` (0: a, 1: b) gets more seeds; the
/// other keeps its measured count. A fixed side bounds the half-width from below
/// (t·sd/√n of its own), so many rows cannot be decided this way: `None` then, and
/// when `max` is below the side's current count. Paired results: `None` (both sides
/// share the seeds; use [`seeds_to_decide`]).
pub fn seeds_to_decide_side(w: &Welch, margin: f64, max: usize, side: usize) -> Option<usize> {
    if w.paired || !(margin_ok(margin) && w.difference.is_finite() && w.se.is_finite()) {
        return None;
    }
    let side = side.min(1);
    smallest_deciding(w.n[side], max, |n| w.projected_side(side, n), margin)
}

/// The smallest n in [max(n0, 2), max] whose projection `at(n)` decides, by bisection
/// (the half-width falls with n); `None` when even `max` does not.
fn smallest_deciding(
    n0: usize,
    max: usize,
    at: impl Fn(usize) -> Welch,
    margin: f64,
) -> Option<usize> {
    let decides = |n: usize| {
        matches!(
            decide(&at(n), margin),
            Verdict::Equivalent | Verdict::Different
        )
    };
    let n0 = n0.max(2);
    if max < n0 || !decides(max) {
        return None;
    }
    // Invariant: decides(hi); lo is the last count known not to decide (or n0 − 1).
    let (mut lo, mut hi) = (n0 - 1, max);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if decides(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

// ---------------------------------------------------------------------------------------
// Report rows
// ---------------------------------------------------------------------------------------

/// Upper limit of the search in [`compare`]'s `seeds_to_decide`: beyond this many seeds
/// per engine a row is reported as not decidable (`null`).
pub const MAX_SEEDS_TO_DECIDE: usize = 1000;

/// Serde helper: `[f64; 2]` with non-finite entries written as `null` (and read back as
/// NaN), the pair analogue of `stats::nan_as_null`.
pub mod nan_pair_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
        v.map(|x| x.is_finite().then_some(x)).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        Ok(<[Option<f64>; 2]>::deserialize(d)?.map(|x| x.unwrap_or(f64::NAN)))
    }
}

/// One comparison row: a metric of engine a against engine b over their seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// mean(a) − mean(b) (null when not computed).
    #[serde(with = "nan_as_null")]
    pub difference: f64,
    /// 90 % confidence interval of the difference (the one the verdict uses).
    #[serde(with = "nan_pair_as_null")]
    pub ci90: [f64; 2],
    /// 95 % confidence interval of the difference (for display).
    #[serde(with = "nan_pair_as_null")]
    pub ci95: [f64; 2],
    /// Equivalence margin, as given (null if not finite).
    #[serde(with = "nan_as_null")]
    pub margin: f64,
    pub verdict: Verdict,
    /// Number of values of a and b, as given.
    pub seeds: [usize; 2],
    /// For an `Inconclusive` row, [`seeds_to_decide`] up to [`MAX_SEEDS_TO_DECIDE`];
    /// `None` otherwise.
    pub seeds_to_decide: Option<usize>,
    /// For an `Inconclusive` row, the seeds of b alone that would decide it with a's
    /// seeds as they are ([`seeds_to_decide_side`]): in `verify` b is the live native
    /// ensemble and a a stored reference, so this is what `--seeds` alone can buy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seeds_to_decide_b: Option<usize>,
    /// Degrees of freedom of the intervals.
    #[serde(with = "nan_as_null")]
    pub dof: f64,
    /// Whether the per-seed paired difference was used.
    pub paired: bool,
}

impl Comparison {
    /// The smallest |difference of the means| that these seed counts, at the measured
    /// spread, would call [`Verdict::Different`]: the margin plus the half-width of the
    /// 90 % interval (a difference must clear the margin by the whole half-width). This
    /// is the power of the row: a true difference below it can at best come out
    /// inconclusive. NaN when the row has no interval.
    pub fn detectable_difference(&self) -> f64 {
        let half = 0.5 * (self.ci90[1] - self.ci90[0]);
        if half.is_finite() && self.margin.is_finite() && self.margin >= 0.0 {
            self.margin + half
        } else {
            f64::NAN
        }
    }
}

/// Compare engine a's values with engine b's at equivalence margin `margin`; `paired`
/// asks for per-seed differences (`a[i]` and `b[i]` from the same seed). Rows that cannot be
/// computed (fewer than 2 values on either side, non-finite values, unequal lengths when
/// paired) are `NotCompared` with NaN numbers and no `seeds_to_decide`; an invalid
/// margin gives `NotCompared` with the statistics still filled in.
pub fn compare(a: &[f64], b: &[f64], margin: f64, paired: bool) -> Comparison {
    let w = if paired {
        self::paired(a, b)
    } else {
        welch(a, b)
    };
    comparison_of(w, [a.len(), b.len()], margin, paired)
}

/// Welch's comparison from summary statistics (mean, sample standard deviation, n) of
/// each side, for stored references that keep only those. `None` unless both n ≥ 2 and
/// all numbers are finite.
pub fn welch_from_stats(a: (f64, f64, usize), b: (f64, f64, usize)) -> Option<Welch> {
    let ((ma, sa, na), (mb, sb, nb)) = (a, b);
    if na < 2 || nb < 2 || ![ma, sa, mb, sb].iter().all(|x| x.is_finite()) {
        return None;
    }
    let (va, vb) = (sa * sa / na as f64, sb * sb / nb as f64);
    Some(Welch {
        difference: ma - mb,
        se: (va + vb).sqrt(),
        dof: welch_dof(va, vb, na, nb),
        n: [na, nb],
        mean: [ma, mb],
        sd: [sa, sb],
        paired: false,
    })
}

/// The [`Comparison`] row of a computed (or not computable: `None`) difference.
pub fn comparison_of(w: Option<Welch>, seeds: [usize; 2], margin: f64, paired: bool) -> Comparison {
    let Some(w) = w else {
        return Comparison {
            difference: f64::NAN,
            ci90: [f64::NAN; 2],
            ci95: [f64::NAN; 2],
            margin,
            verdict: Verdict::NotCompared,
            seeds,
            seeds_to_decide: None,
            seeds_to_decide_b: None,
            dof: f64::NAN,
            paired,
        };
    };
    let verdict = decide(&w, margin);
    let (seeds_to_decide, seeds_to_decide_b) = match verdict {
        Verdict::Inconclusive => (
            self::seeds_to_decide(&w, margin, MAX_SEEDS_TO_DECIDE),
            seeds_to_decide_side(&w, margin, MAX_SEEDS_TO_DECIDE, 1),
        ),
        _ => (None, None),
    };
    Comparison {
        difference: w.difference,
        ci90: w.ci(0.90),
        ci95: w.ci(0.95),
        margin,
        verdict,
        seeds,
        seeds_to_decide,
        seeds_to_decide_b,
        dof: w.dof,
        paired: w.paired,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_rel(got: f64, want: f64, tol: f64, what: &str) {
        let rel = ((got - want) / want).abs();
        assert!(
            rel <= tol,
            "{what}: got {got}, want {want}, rel err {rel:e}"
        );
    }

    #[test]
    fn t_quantile_table_values() {
        // Printed-table values (6-7 significant digits), so compare at 1e-6 relative.
        for (p, dof, want) in [
            (0.95, 1.0, 6.313752),
            (0.95, 2.0, 2.919986),
            (0.975, 2.0, 4.302653),
            (0.95, 10.0, 1.812461),
            (0.975, 30.0, 2.042272),
            (0.975, 1e6, 1.959966),
        ] {
            assert_rel(
                student_t_quantile(p, dof),
                want,
                1e-6,
                &format!("t({p}, {dof})"),
            );
        }
    }

    #[test]
    fn t_quantile_against_scipy() {
        // Reference values: scipy 1.17.1, `scipy.stats.t.ppf(p, dof)` (double precision),
        // run for this test in a throwaway venv. Agreement asked: 1e-10 relative.
        for (p, dof, want) in [
            (0.95, 1.0, 6.313751514675037),
            (0.95, 2.0, 2.9199855803537242),
            (0.975, 2.0, 4.302652729749462),
            (0.95, 10.0, 1.8124611228116756),
            (0.975, 30.0, 2.0422724563012378),
            (0.975, 1e6, 1.959966356814107),
            (0.975, 2.5, 3.5746548420036817),
            (0.95, 3.7, 2.1824938039146007),
            (0.995, 0.5, 4113.964588804174),
            (0.6, 7.3, 0.2627568052507191),
            (0.05, 4.2, -2.1030107450099362),
            (0.999, 1.5, 52.18443000899263),
            (0.95, 0.2, 24026.51498839531),
            // Either side of the switch to Cornish–Fisher at 1e5 dof, and beyond it.
            (0.975, 99_999.0, 1.9599877077718442),
            (1e-20, 99_999.0, -9.264350196384171),
            (0.500000001, 99_999.0, 2.506634470379721e-09),
            (0.975, 100_001.0, 1.9599877072973786),
            (1e-20, 100_001.0, -9.264350156175075),
            (0.500000001, 100_001.0, 2.5066344702543894e-09),
            (0.975, 1e7, 1.959964221767205),
            (1e-20, 1e7, -9.262360187016228),
            // Welch dof of the hand example below, 216/53.
            (0.975, 216.0 / 53.0, 2.7562848743595714),
            (0.95, 216.0 / 53.0, 2.120554166456766),
        ] {
            assert_rel(
                student_t_quantile(p, dof),
                want,
                1e-10,
                &format!("t({p}, {dof})"),
            );
        }
    }

    #[test]
    fn t_quantile_extreme_tails_against_mpmath() {
        // Reference values: mpmath 1.4.1 at 50 digits, rounded to the nearest f64, root of ½ I_{ν/(ν+t²)}(ν/2, ½) = p
        // (`mpmath.betainc(..., regularized=True)` + `findroot`); scipy 1.17.1 cannot be
        // used for the heavy-tail row (its ppf returns ~1e153 there).
        for (p, dof, want) in [
            (1e-300, 1e4, -38.35638432100424),
            (1e-100, 1e4, -21.516974193914982),
            (1e-300, 99_999.0, -37.17467194488096),
            (1e-300, 100_001.0, -37.174669386077135),
            (1e-100, 100_001.0, -21.297598148040603),
            (1e-300, 1e6, -37.05982087277439),
            (0.1, 1e6, -1.2815524121299385),
            (1e-30, 0.13400427210994578, -8.154176054469071e220),
        ] {
            assert_rel(
                student_t_quantile(p, dof),
                want,
                1e-12,
                &format!("t({p}, {dof})"),
            );
        }
        // True value ≈ 10^594, beyond f64.
        assert_eq!(student_t_quantile(1e-30, 0.05), f64::NEG_INFINITY);
    }

    #[test]
    fn t_cdf_against_scipy() {
        // scipy 1.17.1 `scipy.stats.t.cdf(x, dof)`.
        for (x, dof, want) in [
            (2.0, 3.0, 0.9303370157205785),
            (-1.5, 0.7, 0.22018254850962013),
            (10.0, 2.5, 0.9977792521163463),
        ] {
            assert_rel(
                student_t_cdf(x, dof),
                want,
                1e-12,
                &format!("F({x}, {dof})"),
            );
        }
    }

    #[test]
    fn t_quantile_inverts_cdf_and_is_symmetric() {
        for &dof in &[0.05, 0.3, 1.0, 2.5, 7.0, 30.0, 1e3, 99_999.0] {
            for &p in &[
                1e-12, 1e-6, 0.001, 0.025, 0.1, 0.3, 0.4999, 0.5001, 0.7, 0.95, 0.999,
            ] {
                let t = student_t_quantile(p, dof);
                assert!(t.is_finite(), "t({p}, {dof}) = {t}");
                // The CDF itself loses digits as dof → 1e5 (see `student_t_cdf`).
                let tol = if dof > 1e4 { 1e-10 } else { 1e-11 };
                assert_rel(student_t_cdf(t, dof), p, tol, &format!("F(t({p}, {dof}))"));
                // 1 − p is rounded, 1 − (1 − p) is exact: compare those two.
                let pc = 1.0 - p;
                assert_rel(
                    student_t_quantile(pc, dof),
                    -student_t_quantile(1.0 - pc, dof),
                    1e-12,
                    &format!("symmetry at {p}, {dof}"),
                );
            }
        }
    }

    #[test]
    fn t_quantile_large_dof_and_normal_limit() {
        // Standard normal 97.5 % quantile 1.959963984540054 (well-known constant).
        assert_rel(
            student_t_quantile(0.975, f64::INFINITY),
            1.959963984540054,
            1e-13,
            "z",
        );
        assert_rel(
            student_t_quantile(0.975, 1e12),
            1.959963984540054,
            1e-11,
            "t(1e12)",
        );
        // Both sides of the Cornish–Fisher switch agree.
        let below = student_t_quantile(0.975, DOF_NORMAL_LIMIT);
        let above = student_t_quantile(0.975, DOF_NORMAL_LIMIT * (1.0 + 1e-12));
        assert_rel(above, below, 1e-12, "switch");
        // Monotone decreasing in dof.
        let mut prev = f64::INFINITY;
        for k in -2..=12 {
            let t = student_t_quantile(0.95, 10f64.powi(k));
            assert!(t < prev, "not decreasing at 1e{k}: {t} >= {prev}");
            prev = t;
        }
    }

    #[test]
    fn t_quantile_edge_cases() {
        assert_eq!(student_t_quantile(0.5, 3.0), 0.0);
        assert_eq!(student_t_quantile(0.0, 3.0), f64::NEG_INFINITY);
        assert_eq!(student_t_quantile(1.0, 3.0), f64::INFINITY);
        assert!(student_t_quantile(1.5, 3.0).is_nan());
        assert!(student_t_quantile(f64::NAN, 3.0).is_nan());
        assert!(student_t_quantile(0.9, 0.0).is_nan());
        assert!(student_t_quantile(0.9, -1.0).is_nan());
        assert!(student_t_quantile(0.9, f64::NAN).is_nan());
    }

    #[test]
    fn welch_by_hand() {
        // a = 1, 2, 3: mean 2, s_a² = (1 + 0 + 1)/2 = 1, s_a²/n_a = 1/3.
        // b = 2, 4, 6, 8: mean 5, s_b² = (9 + 1 + 1 + 9)/3 = 20/3, s_b²/n_b = 5/3.
        // Δ = 2 − 5 = −3; se² = 1/3 + 5/3 = 2, se = √2.
        // ν = 2² / [(1/3)²/2 + (5/3)²/3] = 4 / (1/18 + 25/27) = 4 / (53/54) = 216/53
        //   = 4.0754717.
        // 95 % CI: −3 ∓ t(0.975, 216/53) √2 = −3 ∓ 2.7562849 × 1.4142136
        //   = [−6.8979755, 0.8979755] (t from scipy, see above).
        let w = welch(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0, 8.0]).unwrap();
        assert_eq!(w.n, [3, 4]);
        assert!(!w.paired);
        assert_rel(w.difference, -3.0, 1e-15, "Δ");
        assert_rel(w.se, 2f64.sqrt(), 1e-15, "se");
        assert_rel(w.dof, 216.0 / 53.0, 1e-14, "ν");
        assert_rel(w.sd[0], 1.0, 1e-15, "s_a");
        assert_rel(w.sd[1], (20.0f64 / 3.0).sqrt(), 1e-15, "s_b");
        let [lo, hi] = w.ci(0.95);
        assert_rel(lo, -6.897975451083129, 1e-10, "ci95 lo");
        assert_rel(hi, 0.8979754510831284, 1e-10, "ci95 hi");
        assert_rel(w.ci(0.90)[0], -5.998916461949932, 1e-10, "ci90 lo");
    }

    #[test]
    fn welch_degenerate_inputs() {
        assert!(welch(&[1.0], &[1.0, 2.0]).is_none());
        assert!(welch(&[1.0, 2.0], &[]).is_none());
        assert!(welch(&[1.0, f64::NAN], &[1.0, 2.0]).is_none());
        // Zero spread on both sides: se = 0, dof falls back to n_a + n_b − 2, CI is a point.
        let w = welch(&[3.0, 3.0, 3.0], &[1.0, 1.0]).unwrap();
        assert_eq!(w.se, 0.0);
        assert_eq!(w.dof, 3.0);
        assert_eq!(w.ci(0.90), [2.0, 2.0]);
        assert_eq!(decide(&w, 2.5), Verdict::Equivalent);
        assert_eq!(decide(&w, 1.5), Verdict::Different);
        // Exactly on the margin: inconclusive, and more seeds cannot help.
        assert_eq!(decide(&w, 2.0), Verdict::Inconclusive);
        assert_eq!(seeds_to_decide(&w, 2.0, 1000), None);
        // Zero spread on one side only: ν = n − 1 of the other.
        let w = welch(&[3.0, 3.0, 3.0], &[1.0, 2.0]).unwrap();
        assert_rel(w.dof, 1.0, 1e-15, "one-sided ν");
        // Paired needs equal lengths.
        assert!(paired(&[1.0, 2.0], &[1.0, 2.0, 3.0]).is_none());
        assert!(paired(&[1.0], &[1.0]).is_none());
    }

    #[test]
    fn invalid_margin_is_not_compared() {
        let w = welch(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0]).unwrap();
        for m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(decide(&w, m), Verdict::NotCompared, "margin {m}");
            assert_eq!(seeds_to_decide(&w, m, 1000), None);
        }
    }

    /// n values with exactly the given mean and sample standard deviation (evenly spaced).
    fn sample(mean: f64, sd: f64, n: usize) -> Vec<f64> {
        let nf = n as f64;
        let sd_z = (nf * (nf + 1.0) / 12.0).sqrt(); // sd of 0, 1, …, n−1
        (0..n)
            .map(|i| mean + sd * (i as f64 - 0.5 * (nf - 1.0)) / sd_z)
            .collect()
    }

    #[test]
    fn sample_helper_has_the_asked_moments() {
        for n in [2, 3, 7, 40] {
            let (m, s) = mean_sd(&sample(3.5, 0.7, n));
            assert_rel(m, 3.5, 1e-14, "mean");
            assert_rel(s, 0.7, 1e-13, "sd");
        }
    }

    #[test]
    fn clearly_equivalent() {
        let a = sample(30.0, 0.01, 5);
        let b = sample(30.0, 0.01, 5);
        let c = compare(&a, &b, 1.0, false);
        assert_eq!(c.verdict, Verdict::Equivalent);
        assert_eq!(c.seeds_to_decide, None);
        assert!(c.ci90[0] > -1.0 && c.ci90[1] < 1.0);
    }

    #[test]
    fn clearly_different() {
        let a = sample(40.0, 0.01, 5);
        let b = sample(30.0, 0.01, 5);
        let c = compare(&a, &b, 2.0, false);
        assert_eq!(c.verdict, Verdict::Different);
        assert_rel(c.difference, 10.0, 1e-12, "Δ");
        let c = compare(&b, &a, 2.0, false);
        assert_eq!(c.verdict, Verdict::Different);
    }

    #[test]
    fn noisy_is_inconclusive_and_seeds_to_decide_decides() {
        // Equivalence side: Δ = 0.5, margin 1.5, sd 1 on both sides, 3 seeds each.
        // Different side: Δ = 4, margin 2, sd 3, 3 and 4 seeds.
        for (ma, mb, sd, na, nb, margin, want) in [
            (30.5, 30.0, 1.0, 3, 3, 1.5, Verdict::Equivalent),
            (34.0, 30.0, 3.0, 3, 4, 2.0, Verdict::Different),
        ] {
            let c = compare(&sample(ma, sd, na), &sample(mb, sd, nb), margin, false);
            assert_eq!(c.verdict, Verdict::Inconclusive);
            let n = c.seeds_to_decide.expect("reachable");
            assert!(n > na.max(nb));
            // Samples of that size with the same means and spreads decide as predicted …
            let c_n = compare(&sample(ma, sd, n), &sample(mb, sd, n), margin, false);
            assert_eq!(c_n.verdict, want, "at n = {n}");
            // … and one seed fewer does not.
            let c_less = compare(
                &sample(ma, sd, n - 1),
                &sample(mb, sd, n - 1),
                margin,
                false,
            );
            assert_eq!(c_less.verdict, Verdict::Inconclusive, "at n = {}", n - 1);
        }
    }

    #[test]
    fn seeds_to_decide_paired_and_limits() {
        // Paired: shared seed-wise offsets, noisy per-seed differences.
        let base = [10.0, 25.0, 17.0, 31.0];
        let a: Vec<f64> = base
            .iter()
            .zip([0.3, -0.4, 0.5, -0.2])
            .map(|(b, e)| b + e)
            .collect();
        let b: Vec<f64> = base
            .iter()
            .zip([-0.2, 0.3, -0.6, 0.4])
            .map(|(b, e)| b + e)
            .collect();
        let w = paired(&a, &b).unwrap();
        assert_eq!(decide(&w, 1.0), Verdict::Inconclusive);
        let n = seeds_to_decide(&w, 1.0, 1000).unwrap();
        assert!(n > 4);
        assert_ne!(decide(&w.projected(n), 1.0), Verdict::Inconclusive);
        assert_eq!(decide(&w.projected(n - 1), 1.0), Verdict::Inconclusive);
        // A cap below the answer gives None, and so does one below the current count.
        assert_eq!(seeds_to_decide(&w, 1.0, n - 1), None);
        assert_eq!(seeds_to_decide(&w, 1.0, 3), None);
        // An already decided row answers with its current count.
        let w = welch(&sample(0.0, 0.01, 4), &sample(0.0, 0.01, 6)).unwrap();
        assert_eq!(seeds_to_decide(&w, 1.0, 1000), Some(6));
        // Difference on the margin: never decides.
        let w = welch(&sample(1.0, 0.5, 4), &sample(0.0, 0.5, 4)).unwrap();
        assert_rel(w.difference, 1.0, 1e-12, "Δ");
        let on_margin = w.difference;
        assert_eq!(seeds_to_decide(&w, on_margin, 100_000), None);
    }

    #[test]
    fn seeds_to_decide_on_one_side_only() {
        // a: a stored reference, 20 seeds of sd 1 (fixed); b: 5 live seeds of sd 2.
        // Δ = 0.5 at margin 2: equivalence needs h90 < 1.5; with b → ∞ the half-width
        // falls to t(0.95, 19)·1/√20 = 1.729·0.2236 = 0.387, so b alone can decide.
        let w = welch_from_stats((0.5, 1.0, 20), (0.0, 2.0, 5)).unwrap();
        assert_eq!(decide(&w, 2.0), Verdict::Inconclusive);
        let nb = seeds_to_decide_side(&w, 2.0, 1000, 1).unwrap();
        let at = |n| w.projected_side(1, n);
        assert_eq!(at(nb).n, [20, nb]);
        assert_eq!(decide(&at(nb), 2.0), Verdict::Equivalent);
        assert_eq!(decide(&at(nb - 1), 2.0), Verdict::Inconclusive);
        // by hand at the answer: se² = 1/20 + 4/nb, h = t(0.95, ν) se < 1.5
        let se = (1.0 / 20.0 + 4.0 / nb as f64).sqrt();
        assert_rel(at(nb).se, se, 1e-14, "se");
        // fewer seeds than both sides at nb each (the per-engine answer counts both)
        let both = seeds_to_decide(&w, 2.0, 1000).unwrap();
        assert!(both >= 20, "{both}");
        // Δ = 1.8: the fixed side alone leaves h ≥ 0.387 > 0.2, so b alone never decides,
        // while more seeds on both sides do
        let w = welch_from_stats((1.8, 1.0, 20), (0.0, 2.0, 5)).unwrap();
        assert_eq!(seeds_to_decide_side(&w, 2.0, 100_000, 1), None);
        assert!(seeds_to_decide(&w, 2.0, 1000).is_some());
        // a comparison row carries it for inconclusive rows only
        let c = comparison_of(
            welch_from_stats((0.5, 1.0, 20), (0.0, 2.0, 5)),
            [20, 5],
            2.0,
            false,
        );
        assert_eq!(c.seeds_to_decide_b, Some(nb));
        let c = comparison_of(
            welch_from_stats((0.0, 0.1, 20), (0.0, 0.1, 5)),
            [20, 5],
            2.0,
            false,
        );
        assert_eq!(
            (c.verdict, c.seeds_to_decide_b),
            (Verdict::Equivalent, None)
        );
    }

    #[test]
    fn noise_never_makes_equivalent() {
        // Over a grid of differences, spreads, seed counts and margins: a row whose 90 %
        // half-width reaches the margin is never Equivalent, and growing the spread never
        // turns a non-equivalent row into an equivalent one.
        let mut rows = 0;
        for &n in &[2usize, 3, 5, 10, 30] {
            for &margin in &[0.5, 1.0, 2.0] {
                for &d in &[0.0, 0.2, 0.7, 1.5, 3.0] {
                    let mut was_equivalent = true;
                    for &sd in &[0.001, 0.05, 0.2, 0.5, 1.0, 2.0, 5.0, 20.0] {
                        let w = welch(&sample(d, sd, n), &sample(0.0, sd, n)).unwrap();
                        let v = decide(&w, margin);
                        if w.half_width(0.90) >= margin {
                            assert_ne!(v, Verdict::Equivalent, "n {n} m {margin} Δ {d} sd {sd}");
                        }
                        if v == Verdict::Equivalent {
                            assert!(was_equivalent, "noise made it pass: n {n} Δ {d} sd {sd}");
                        }
                        was_equivalent = v == Verdict::Equivalent;
                        rows += 1;
                    }
                }
            }
        }
        assert_eq!(rows, 5 * 3 * 5 * 8);
    }

    #[test]
    fn wide_95_interval_can_still_be_equivalent_at_tost_5_percent() {
        // The verdict uses the 90 % interval (TOST at 5 %). A row whose 95 % half-width
        // exceeds the margin while its 90 % half-width fits is Equivalent by design.
        // Δ = 0, sd 1, 10 seeds each: se = √0.2 = 0.4472, ν = 18,
        // h90 = 1.734064 × 0.4472 = 0.7755, h95 = 2.100922 × 0.4472 = 0.9396.
        let w = welch(&sample(0.0, 1.0, 10), &sample(0.0, 1.0, 10)).unwrap();
        let margin = 0.85;
        assert!(w.half_width(0.95) > margin && w.half_width(0.90) < margin);
        assert_eq!(decide(&w, margin), Verdict::Equivalent);
    }

    #[test]
    fn old_combined_ci_rule_passes_on_noise() {
        // Δ = 3 with margin 1, but very noisy: the old "|Δ| ≤ √(c₁² + c₂²)" says agree,
        // the equivalence test says it cannot tell.
        let a = sample(33.0, 4.0, 3);
        let b = sample(30.0, 4.0, 3);
        let c95 = |v: &[f64]| {
            let (_, s) = mean_sd(v);
            student_t_quantile(0.975, (v.len() - 1) as f64) * s / (v.len() as f64).sqrt()
        };
        let old_agree = 3.0 <= (c95(&a).powi(2) + c95(&b).powi(2)).sqrt();
        assert!(old_agree);
        assert_eq!(compare(&a, &b, 1.0, false).verdict, Verdict::Inconclusive);
    }

    #[test]
    fn swapping_samples_negates_difference_keeps_verdict() {
        let cases: [(Vec<f64>, Vec<f64>, f64); 4] = [
            (sample(30.0, 0.01, 5), sample(30.0, 0.01, 4), 1.0),
            (sample(40.0, 0.1, 5), sample(30.0, 0.3, 3), 2.0),
            (sample(30.5, 1.0, 3), sample(30.0, 2.0, 6), 1.5),
            (vec![1.0, 2.5, 2.0, 4.0], vec![2.0, 2.2, 3.9, 4.4], 1.0),
        ];
        for (a, b, m) in &cases {
            for pair in [false, true] {
                if pair && a.len() != b.len() {
                    continue;
                }
                let ab = compare(a, b, *m, pair);
                let ba = compare(b, a, *m, pair);
                assert_eq!(ab.difference, -ba.difference);
                assert_eq!(ab.verdict, ba.verdict);
                assert_eq!(ab.seeds_to_decide, ba.seeds_to_decide);
                assert_rel(ab.ci90[0], -ba.ci90[1], 1e-12, "ci90 mirrored");
                assert_eq!(ab.seeds, [ba.seeds[1], ba.seeds[0]]);
            }
        }
    }

    #[test]
    fn paired_is_narrower_with_seedwise_offset() {
        // Seeds spread the metric by ±20 units (the packing), the two codes differ per seed
        // by 0.5 ± 0.1: paired sees the 0.5, Welch drowns it in the seed spread.
        let base = [10.0, 20.0, 30.0, 40.0, 50.0];
        let a: Vec<f64> = base
            .iter()
            .zip([0.1, -0.1, 0.05, 0.0, -0.05])
            .map(|(x, e)| x + e)
            .collect();
        let b: Vec<f64> = base
            .iter()
            .zip([-0.05, 0.1, 0.0, 0.05, -0.1])
            .map(|(x, e)| x - 0.5 + e)
            .collect();
        let wp = paired(&a, &b).unwrap();
        let ww = welch(&a, &b).unwrap();
        assert!(wp.paired && !ww.paired);
        assert_rel(wp.difference, ww.difference, 1e-12, "same Δ");
        assert_rel(wp.difference, 0.5, 1e-12, "Δ");
        assert_eq!(wp.dof, 4.0);
        assert!(wp.half_width(0.90) < 0.05 * ww.half_width(0.90));
        assert_eq!(decide(&wp, 1.0), Verdict::Equivalent);
        assert_eq!(decide(&ww, 1.0), Verdict::Inconclusive);
        assert_eq!(decide(&wp, 0.2), Verdict::Different);
        assert!(compare(&a, &b, 1.0, true).paired);
    }

    #[test]
    fn not_compared_rows_serialize_nulls() {
        let c = compare(&[1.0], &[1.0, 2.0], 1.0, false);
        assert_eq!(c.verdict, Verdict::NotCompared);
        assert_eq!(c.seeds, [1, 2]);
        let json = serde_json::to_value(c).unwrap();
        assert_eq!(
            json,
            serde_json::json!({
                "difference": null, "ci90": [null, null], "ci95": [null, null],
                "margin": 1.0, "verdict": "not-compared", "seeds": [1, 2],
                "seeds_to_decide": null, "dof": null, "paired": false
            })
        );
        let back: Comparison = serde_json::from_value(json).unwrap();
        assert!(back.difference.is_nan() && back.ci90[1].is_nan() && back.dof.is_nan());
        assert_eq!(back.verdict, Verdict::NotCompared);
        // Unequal lengths when paired.
        let c = compare(&[1.0, 2.0], &[1.0, 2.0, 3.0], 1.0, true);
        assert_eq!(c.verdict, Verdict::NotCompared);
        assert!(c.paired);
    }

    #[test]
    fn comparison_round_trips_and_verdict_spellings() {
        let c = compare(&sample(30.5, 1.0, 3), &sample(30.0, 1.0, 3), 1.5, false);
        let s = serde_json::to_string(&c).unwrap();
        assert!(s.contains("\"verdict\":\"inconclusive\""), "{s}");
        let back: Comparison = serde_json::from_str(&s).unwrap();
        assert_eq!(back, c);
        for v in [
            Verdict::Equivalent,
            Verdict::Different,
            Verdict::Inconclusive,
            Verdict::NotCompared,
        ] {
            let s = serde_json::to_string(&v).unwrap();
            assert_eq!(s, format!("\"{}\"", v.as_str()));
            assert_eq!(v.to_string(), v.as_str());
            assert_eq!(serde_json::from_str::<Verdict>(&s).unwrap(), v);
        }
        assert_eq!(Verdict::NotCompared.as_str(), "not-compared");
    }

    #[test]
    fn detectable_difference_is_the_edge_of_different() {
        // The half-width depends only on the spreads and counts, so shifting b's mean
        // moves the verdict across `detectable_difference` exactly.
        let (sd, n, margin) = (1.3, 5, 2.0);
        let at = |d: f64| {
            let w = welch_from_stats((d, sd, n), (0.0, sd, n)).unwrap();
            comparison_of(Some(w), [n, n], margin, false)
        };
        let edge = at(0.0).detectable_difference();
        let t = student_t_quantile(0.95, at(0.0).dof);
        let expect = margin + t * (2.0 * sd * sd / n as f64).sqrt();
        assert!((edge - expect).abs() < 1e-12, "{edge} vs {expect}");
        assert_eq!(at(edge + 1e-6).verdict, Verdict::Different);
        assert_eq!(at(-edge - 1e-6).verdict, Verdict::Different);
        assert_ne!(at(edge - 1e-6).verdict, Verdict::Different);
        assert!(
            comparison_of(None, [1, 1], margin, false)
                .detectable_difference()
                .is_nan()
        );
    }
}
