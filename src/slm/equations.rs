//! The model as diffsol equations with an analytic sparsity pattern.
//!
//! diffsol's closure builder finds the Jacobian's sparsity by probing with NaNs, one
//! batch lane per column: O(n²) memory and time, which dominated the solve (tens of
//! MB per solve at 480 cells, 1.5 GB at 2000). The pattern of the upwind scheme is
//! known, so it is given here ([`Model::jacobian_pattern`]); the Jacobian values are
//! still computed by diffsol's graph colouring from our exact Jacobian-vector product
//! (the block-bidiagonal pattern needs a handful of colours, independent of n).

use super::model::Model;
use diffsol::matrix::sparsity::MatrixSparsity;
use diffsol::{
    ConstantOp, FaerContext, FaerSparseMat, FaerVec, JacobianColoring, LinearOp, NonLinearOp,
    NonLinearOpJacobian, OdeEquations, OdeEquationsRef, Op, ParameterisedOp, UnitCallable, Vector,
};
use std::cell::Cell;

type M = FaerSparseMat<f64>;
type V = FaerVec<f64>;
type Sparsity = <M as diffsol::Matrix>::Sparsity;

/// The SLM DAE for diffsol, borrowing the [`Model`].
pub struct SlmEquations<'a> {
    pub model: &'a Model,
    n: usize,
    ctx: FaerContext,
    rhs_sparsity: Sparsity,
    rhs_coloring: JacobianColoring<M>,
    mass_sparsity: Sparsity,
    mass_coloring: JacobianColoring<M>,
    /// Right-hand side evaluations.
    pub rhs_calls: Cell<usize>,
    /// Jacobian-vector products.
    pub jac_muls: Cell<usize>,
    /// Jacobian matrix assemblies.
    pub jac_evals: Cell<usize>,
}

impl<'a> SlmEquations<'a> {
    /// Equations for `model`, with its sparsity pattern and colourings.
    pub fn new(model: &'a Model) -> std::result::Result<Self, String> {
        let n = model.n_unknowns();
        let ctx = FaerContext::default();
        let nz = model.jacobian_pattern();
        let rhs_sparsity = <Sparsity as MatrixSparsity<M>>::try_from_indices(n, n, nz.clone())
            .map_err(|e| format!("Jacobian sparsity: {e}"))?;
        let rhs_coloring = JacobianColoring::new(&rhs_sparsity, &nz, ctx);
        let mz: Vec<(usize, usize)> = (0..n)
            .filter(|&i| model.mass_diagonal(i) != 0.0)
            .map(|i| (i, i))
            .collect();
        let mass_sparsity = <Sparsity as MatrixSparsity<M>>::try_from_indices(n, n, mz.clone())
            .map_err(|e| format!("mass sparsity: {e}"))?;
        let mass_coloring = JacobianColoring::new(&mass_sparsity, &mz, ctx);
        Ok(Self {
            model,
            n,
            ctx,
            rhs_sparsity,
            rhs_coloring,
            mass_sparsity,
            mass_coloring,
            rhs_calls: Cell::new(0),
            jac_muls: Cell::new(0),
            jac_evals: Cell::new(0),
        })
    }
}

/// Right-hand side operator.
pub struct Rhs<'e, 'a> {
    eqn: &'e SlmEquations<'a>,
}
/// Mass matrix operator.
pub struct Mass<'e, 'a> {
    eqn: &'e SlmEquations<'a>,
}
/// Initial condition.
pub struct Init<'e, 'a> {
    eqn: &'e SlmEquations<'a>,
}

macro_rules! op_impl {
    ($t:ident) => {
        impl Op for $t<'_, '_> {
            type M = M;
            type V = V;
            type T = f64;
            type C = FaerContext;
            fn nstates(&self) -> usize {
                self.eqn.n
            }
            fn nout(&self) -> usize {
                self.eqn.n
            }
            fn nparams(&self) -> usize {
                0
            }
            fn context(&self) -> &FaerContext {
                &self.eqn.ctx
            }
        }
    };
}
op_impl!(Rhs);
op_impl!(Mass);
op_impl!(Init);

impl NonLinearOp for Rhs<'_, '_> {
    fn call_inplace(&self, x: &V, _t: f64, y: &mut V) {
        self.eqn.rhs_calls.set(self.eqn.rhs_calls.get() + 1);
        let m = self.eqn.model;
        y.for_each_batch_host([x], |y, [x], _| m.rhs(x, y));
    }
}

impl NonLinearOpJacobian for Rhs<'_, '_> {
    fn jac_mul_inplace(&self, x: &V, _t: f64, v: &V, y: &mut V) {
        self.eqn.jac_muls.set(self.eqn.jac_muls.get() + 1);
        let m = self.eqn.model;
        y.for_each_batch_host([x, v], |y, [x, v], _| m.jac_mul(x, v, y));
    }
    fn jacobian_inplace(&self, x: &V, t: f64, y: &mut M) {
        self.eqn.jac_evals.set(self.eqn.jac_evals.get() + 1);
        self.eqn.rhs_coloring.jacobian_inplace(self, x, t, y);
    }
    fn jacobian_sparsity(&self) -> Option<Sparsity> {
        Some(self.eqn.rhs_sparsity.clone())
    }
}

impl LinearOp for Mass<'_, '_> {
    fn gemv_inplace(&self, x: &V, _t: f64, beta: f64, y: &mut V) {
        let m = self.eqn.model;
        y.for_each_batch_host([x], |y, [x], _| {
            for i in 0..x.len() {
                y[i] = m.mass_diagonal(i) * x[i] + beta * y[i];
            }
        });
    }
    fn matrix_inplace(&self, t: f64, y: &mut M) {
        self.eqn.mass_coloring.matrix_inplace(self, t, y);
    }
    fn sparsity(&self) -> Option<Sparsity> {
        Some(self.eqn.mass_sparsity.clone())
    }
}

impl ConstantOp for Init<'_, '_> {
    fn call_inplace(&self, _t: f64, y: &mut V) {
        let m = self.eqn.model;
        y.for_each_batch_host([], |y, [], _| m.initial_state(y));
    }
}

impl Op for SlmEquations<'_> {
    type M = M;
    type V = V;
    type T = f64;
    type C = FaerContext;
    fn nstates(&self) -> usize {
        self.n
    }
    fn nout(&self) -> usize {
        self.n
    }
    fn nparams(&self) -> usize {
        0
    }
    fn context(&self) -> &FaerContext {
        &self.ctx
    }
}

impl<'e, 'a> OdeEquationsRef<'e> for SlmEquations<'a> {
    type Rhs = Rhs<'e, 'a>;
    type Mass = Mass<'e, 'a>;
    type Init = Init<'e, 'a>;
    type Root = ParameterisedOp<'e, UnitCallable<M>>;
    type Out = ParameterisedOp<'e, UnitCallable<M>>;
    type Reset = ParameterisedOp<'e, UnitCallable<M>>;
}

impl<'a> OdeEquations for SlmEquations<'a> {
    fn rhs(&self) -> Rhs<'_, 'a> {
        Rhs { eqn: self }
    }
    fn mass(&self) -> Option<Mass<'_, 'a>> {
        Some(Mass { eqn: self })
    }
    fn init(&self) -> Init<'_, 'a> {
        Init { eqn: self }
    }
    fn set_params(&mut self, _p: &V) {}
    fn get_params(&self, _p: &mut V) {}
}
