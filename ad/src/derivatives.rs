//! Exact derivatives of small local functions by forward-mode dual numbers.
//!
//! A [`VectorFn`] is written once, generic over [`Scalar`]; [`Evaluator`] is its
//! object-safe `f64` view, implemented for every `VectorFn`, and it is the one place that
//! chooses which dual types run:
//!
//! * Jacobian: one `DualSVec64<n>` pass of exactly the input count n up to 16, passes
//!   over chunks of 16 input columns beyond that;
//! * Hessian of wᵀf: one `Dual2SVec64<n>` pass for up to [`DUAL2_MAX`] inputs (the whole
//!   symmetric Hessian at once), `HyperDualSVec64<8, 8>` passes over the upper-triangular
//!   chunk pairs beyond that.
//!
//! Only statically sized duals are used: dynamically sized ones allocate on every
//! arithmetic operation and are an order of magnitude slower. Keep local functions
//! small (per muscle, per contact point, per node) and assemble sparse matrices from them
//! ([`crate::assembly`]).

use crate::Scalar;
use num_dual::{Dual2SVec64, DualSVec64, HyperDualSVec64};

/// A small vector function y = f(x), written once for every scalar type.
///
/// Implementations must be pure (same input, same output) and must write every output.
pub trait VectorFn: Send + Sync {
    /// Number of inputs.
    fn n_in(&self) -> usize;
    /// Number of outputs.
    fn n_out(&self) -> usize;
    /// Evaluate `y = f(x)`; `x.len() == n_in()`, `y.len() == n_out()`.
    fn eval<D: Scalar>(&self, x: &[D], y: &mut [D]);
}

/// The object-safe, `f64`-only view of a [`VectorFn`]: values, dense Jacobian and dense
/// Hessian of the weighted sum of outputs.
///
/// Dense local blocks are row-major: `jac[i * n_in + j] = ∂y_i/∂x_j`,
/// `hess[i * n_in + j] = ∂²(Σ_k w_k y_k)/∂x_i∂x_j` (symmetric, both triangles written).
pub trait Evaluator: Send + Sync {
    /// Number of inputs.
    fn n_in(&self) -> usize;
    /// Number of outputs.
    fn n_out(&self) -> usize;
    /// `y = f(x)`.
    fn values(&self, x: &[f64], y: &mut [f64]);
    /// `y = f(x)` and the dense m×n Jacobian.
    fn jacobian(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]);
    /// The dense n×n Hessian of wᵀf(x).
    fn hessian(&self, x: &[f64], w: &[f64], hess: &mut [f64]);
    /// [`Evaluator::jacobian`] given the function's structural Jacobian pattern: functions
    /// too wide for one dual pass skip the passes whose columns the pattern proves zero.
    fn jacobian_with_pattern(&self, x: &[f64], y: &mut [f64], pattern: &crate::Pattern, jac: &mut [f64]) {
        let _ = pattern;
        self.jacobian(x, y, jac)
    }
    /// [`Evaluator::hessian`] given the function's structural Hessian pattern (upper
    /// triangle): functions too wide for one dual pass skip the chunk pairs the pattern
    /// proves zero (e.g. a multibody residual, linear in the accelerations).
    fn hessian_with_pattern(&self, x: &[f64], w: &[f64], pattern: &crate::Pattern, hess: &mut [f64]) {
        let _ = pattern;
        self.hessian(x, w, hess)
    }
    /// A positive-semidefinite version of [`Evaluator::hessian`]: eigenvalues below
    /// `margin` raised to it over the inputs the Hessian involves. Structured functions
    /// ([`crate::structured::Composed`]) clip each element instead, which keeps the
    /// sparsity.
    fn hessian_psd(&self, x: &[f64], w: &[f64], margin: f64, hess: &mut [f64]) {
        self.hessian(x, w, hess);
        clip_psd(hess, x.len(), margin);
    }
    /// [`Evaluator::hessian_psd`] given the exact Hessian's structural pattern (upper
    /// triangle), which functions evaluated as one dense block use as
    /// [`Evaluator::hessian_with_pattern`] does; the others ignore it.
    fn hessian_psd_with_pattern(&self, x: &[f64], w: &[f64], margin: f64, pattern: &crate::Pattern, hess: &mut [f64]) {
        let _ = pattern;
        self.hessian_psd(x, w, margin, hess)
    }
}

/// Raise the eigenvalues of the symmetric dense n×n `h` to at least `margin`, over the
/// rows and columns that are not entirely zero (inputs without curvature stay zero, so the
/// pattern of a block does not grow beyond its active inputs).
pub fn clip_psd(h: &mut [f64], n: usize, margin: f64) {
    let act: Vec<usize> = (0..n).filter(|&i| (0..n).any(|j| h[i * n + j] != 0.0)).collect();
    let k = act.len();
    if k == 0 {
        return;
    }
    if k == 1 {
        let d = &mut h[act[0] * n + act[0]];
        *d = d.max(margin);
        return;
    }
    let m = nalgebra::DMatrix::from_fn(k, k, |a, b| h[act[a] * n + act[b]]);
    let eig = nalgebra::SymmetricEigen::new(m);
    if eig.eigenvalues.iter().all(|&l| l >= margin) {
        return;
    }
    let d = eig.eigenvalues.map(|l| l.max(margin));
    let c = &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&d) * eig.eigenvectors.transpose();
    for a in 0..k {
        for b in 0..k {
            h[act[a] * n + act[b]] = c[(a, b)];
        }
    }
}

/// Largest input count for which the Hessian is taken in one `Dual2SVec64` pass.
pub const DUAL2_MAX: usize = 16;
/// Chunk width of the hyper-dual passes used for Hessians of larger functions.
const HYPER_CHUNK: usize = 8;
/// Chunk width of the dual passes used for Jacobians of functions of more than 16 inputs.
const JAC_CHUNK: usize = 16;

impl<F: VectorFn> Evaluator for F {
    fn n_in(&self) -> usize {
        VectorFn::n_in(self)
    }
    fn n_out(&self) -> usize {
        VectorFn::n_out(self)
    }
    fn values(&self, x: &[f64], y: &mut [f64]) {
        self.eval(x, y)
    }
    fn jacobian(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
        jacobian_dense(self, x, y, jac)
    }
    fn hessian(&self, x: &[f64], w: &[f64], hess: &mut [f64]) {
        hessian_dense(self, x, w, hess)
    }
    /// Why: a path constraint on an interval's 132 inputs that reaches a few of them (the
    /// gait problem's vertical ground force: one node's positions and velocities) otherwise
    /// pays for all nine 16-wide passes.
    fn jacobian_with_pattern(&self, x: &[f64], y: &mut [f64], pattern: &crate::Pattern, jac: &mut [f64]) {
        let n = x.len();
        if n <= JAC_CHUNK {
            return jacobian_dense(self, x, y, jac);
        }
        assert_eq!(jac.len(), y.len() * n, "jacobian: output has {} entries, needs {}", jac.len(), y.len() * n);
        let mut needed = vec![false; n.div_ceil(JAC_CHUNK)];
        pattern.entries().for_each(|(_, j)| needed[j / JAC_CHUNK] = true);
        jac.fill(0.0);
        if !needed.contains(&true) {
            return self.eval(x, y);
        }
        for c in (0..needed.len()).filter(|&c| needed[c]) {
            jac_pass::<F, JAC_CHUNK>(self, x, c * JAC_CHUNK, y, jac);
        }
    }
    fn hessian_with_pattern(&self, x: &[f64], w: &[f64], pattern: &crate::Pattern, hess: &mut [f64]) {
        let n = x.len();
        if n <= DUAL2_MAX {
            return hessian_dense(self, x, w, hess);
        }
        let nc = n.div_ceil(HYPER_CHUNK);
        let mut needed = vec![false; nc * nc];
        for (i, j) in pattern.entries() {
            let (a, b) = (i / HYPER_CHUNK, j / HYPER_CHUNK);
            needed[a.min(b) * nc + a.max(b)] = true;
        }
        hess_hyper_chunks(self, x, w, hess, |bi, bj| needed[bi * nc + bj]);
    }
    /// Why: a path constraint or goal on an interval's 100+ inputs that involves a few of
    /// them (a contact force: one node's positions and velocities) otherwise pays for
    /// every chunk pair of the dense Hessian (measured on the gait problem with the
    /// vertical-force bound: derivatives 90–410 ms per SQP iteration instead of 5–17 ms).
    fn hessian_psd_with_pattern(&self, x: &[f64], w: &[f64], margin: f64, pattern: &crate::Pattern, hess: &mut [f64]) {
        self.hessian_with_pattern(x, w, pattern, hess);
        clip_psd(hess, x.len(), margin);
    }
}

/// `f`'s derivatives in passes of one dual width each: Jacobians in 16-wide duals
/// (chunks of 16 inputs), Hessians in the 8 × 8 hyper-dual chunk pairs. So `f`'s code is
/// compiled for three scalar types instead of the ~35 the exact-width dispatch of
/// [`Evaluator`] for a plain [`VectorFn`] instantiates (a width per input count).
///
/// Why: for functions whose input count varies at run time over a small range (a test
/// collection, a prototype), compile time matters more than the microseconds that wider
/// duals cost. Measured on the Hock–Schittkowski test (31 problems of 2–10 variables, one
/// `VectorFn` over all of them): 738 CPU-seconds to compile with the exact widths.
/// The derivatives are the same to round-off; large structured problems should keep the
/// exact widths (a 5-input block in 16-wide duals does three times the work).
#[derive(Clone, Debug)]
pub struct SingleWidth<F>(pub F);

impl<F: VectorFn> Evaluator for SingleWidth<F> {
    fn n_in(&self) -> usize {
        self.0.n_in()
    }
    fn n_out(&self) -> usize {
        self.0.n_out()
    }
    fn values(&self, x: &[f64], y: &mut [f64]) {
        self.0.eval(x, y)
    }
    fn jacobian(&self, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
        let n = x.len();
        assert_eq!(jac.len(), y.len() * n, "jacobian: output has {} entries, needs {}", jac.len(), y.len() * n);
        if n == 0 {
            return self.0.eval(x, y);
        }
        jacobian_in_chunks(&self.0, x, y, jac);
    }
    fn hessian(&self, x: &[f64], w: &[f64], hess: &mut [f64]) {
        let n = x.len();
        assert_eq!(hess.len(), n * n, "hessian: output has {} entries, needs {}", hess.len(), n * n);
        if n > 0 {
            hess_hyper_chunks(&self.0, x, w, hess, |_, _| true);
        }
    }
}

/// Values and dense row-major Jacobian of `f` at `x`.
pub fn jacobian_dense<F: VectorFn + ?Sized>(f: &F, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
    let n = f.n_in();
    let m = f.n_out();
    assert_eq!(x.len(), n, "jacobian: x has {} entries, the function takes {n}", x.len());
    assert_eq!(jac.len(), m * n, "jacobian: output has {} entries, needs {}", jac.len(), m * n);
    assert_eq!(y.len(), m, "jacobian: y has {} entries, the function gives {m}", y.len());
    if n == 0 {
        f.eval(x, y);
        return;
    }
    // exact static widths up to 16: the cost of a dual operation grows with its width,
    // so a 5-input block in 8-wide duals would pay 60 % for nothing
    macro_rules! exact {
        ($($k:literal)*) => {
            match n {
                $($k => jac_pass::<F, $k>(f, x, 0, y, jac),)*
                _ => jacobian_in_chunks(f, x, y, jac),
            }
        };
    }
    exact!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
}

/// The Jacobian in forward passes of 16 columns each (the last one clipped).
fn jacobian_in_chunks<F: VectorFn + ?Sized>(f: &F, x: &[f64], y: &mut [f64], jac: &mut [f64]) {
    for c0 in (0..x.len()).step_by(JAC_CHUNK) {
        jac_pass::<F, JAC_CHUNK>(f, x, c0, y, jac);
    }
}

/// One forward pass seeding columns `c0 .. c0 + K` (clipped to n).
fn jac_pass<F: VectorFn + ?Sized, const K: usize>(f: &F, x: &[f64], c0: usize, y: &mut [f64], jac: &mut [f64]) {
    let n = x.len();
    let m = y.len();
    let xd: Vec<DualSVec64<K>> = x
        .iter()
        .enumerate()
        .map(|(j, &v)| {
            let d = DualSVec64::<K>::from_re(v);
            if j >= c0 && j < c0 + K {
                d.derivative(j - c0)
            } else {
                d
            }
        })
        .collect();
    let mut yd = vec![DualSVec64::<K>::from_re(0.0); m];
    f.eval(&xd, &mut yd);
    let width = K.min(n - c0);
    for (i, yi) in yd.iter().enumerate() {
        y[i] = yi.re;
        let row = &mut jac[i * n + c0..i * n + c0 + width];
        match &yi.eps.0 {
            Some(e) => row.copy_from_slice(&e.as_slice()[..width]),
            None => row.fill(0.0),
        }
    }
}

/// Dense symmetric row-major Hessian of wᵀf at `x`.
pub fn hessian_dense<F: VectorFn + ?Sized>(f: &F, x: &[f64], w: &[f64], hess: &mut [f64]) {
    let n = f.n_in();
    let m = f.n_out();
    assert_eq!(x.len(), n, "hessian: x has {} entries, the function takes {n}", x.len());
    assert_eq!(w.len(), m, "hessian: w has {} entries, the function gives {m}", w.len());
    assert_eq!(hess.len(), n * n, "hessian: output has {} entries, needs {}", hess.len(), n * n);
    macro_rules! exact {
        ($($k:literal)*) => {
            match n {
                0 => {}
                $($k => hess_dual2::<F, $k>(f, x, w, hess),)*
                _ => hess_hyper_chunks(f, x, w, hess, |_, _| true),
            }
        };
    }
    exact!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
}

fn hess_dual2<F: VectorFn + ?Sized, const K: usize>(f: &F, x: &[f64], w: &[f64], hess: &mut [f64]) {
    let n = x.len();
    let xd: Vec<Dual2SVec64<K>> =
        x.iter().enumerate().map(|(j, &v)| Dual2SVec64::<K>::from_re(v).derivative(j)).collect();
    let mut yd = vec![Dual2SVec64::<K>::from_re(0.0); w.len()];
    f.eval(&xd, &mut yd);
    hess.fill(0.0);
    for (yi, &wi) in yd.iter().zip(w) {
        if wi == 0.0 {
            continue;
        }
        if let Some(h) = &yi.v2.0 {
            for i in 0..n {
                for j in 0..n {
                    hess[i * n + j] += wi * h[(i, j)];
                }
            }
        }
    }
}

/// The Hessian from hyper-dual passes over the upper-triangular chunk pairs (bi ≤ bj) for
/// which `needed(bi, bj)`; the others are left zero.
fn hess_hyper_chunks<F: VectorFn + ?Sized>(
    f: &F,
    x: &[f64],
    w: &[f64],
    hess: &mut [f64],
    needed: impl Fn(usize, usize) -> bool,
) {
    let nc = x.len().div_ceil(HYPER_CHUNK);
    hess.fill(0.0);
    for bi in 0..nc {
        for bj in bi..nc {
            if needed(bi, bj) {
                hess_hyper_block(f, x, w, bi * HYPER_CHUNK, bj * HYPER_CHUNK, hess);
            }
        }
    }
}

/// The block rows r0..r0+8 × columns c0..c0+8 of the Hessian (and its mirror).
fn hess_hyper_block<F: VectorFn + ?Sized>(f: &F, x: &[f64], w: &[f64], r0: usize, c0: usize, hess: &mut [f64]) {
    const K: usize = HYPER_CHUNK;
    let n = x.len();
    let xd: Vec<HyperDualSVec64<K, K>> = x
        .iter()
        .enumerate()
        .map(|(j, &v)| {
            let mut d = HyperDualSVec64::<K, K>::from_re(v);
            if j >= r0 && j < r0 + K {
                d = d.derivative1(j - r0);
            }
            if j >= c0 && j < c0 + K {
                d = d.derivative2(j - c0);
            }
            d
        })
        .collect();
    let mut yd = vec![HyperDualSVec64::<K, K>::from_re(0.0); w.len()];
    f.eval(&xd, &mut yd);
    let (rw, cw) = (K.min(n - r0), K.min(n - c0));
    for a in 0..rw {
        for b in 0..cw {
            let mut s = 0.0;
            for (yi, &wi) in yd.iter().zip(w) {
                if let Some(h) = &yi.eps1eps2.0 {
                    s += wi * h[(a, b)];
                }
            }
            hess[(r0 + a) * n + c0 + b] = s;
            hess[(c0 + b) * n + r0 + a] = s;
        }
    }
}
