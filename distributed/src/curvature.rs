//! Curvature of a central solution and what it means for the exchange.
//!
//! Without constraint rows the central conditions `F(U)` are the gradient of the discretised
//! cost, so their Jacobian ([`crate::fixed_time::jacobian`]) is the reduced Hessian `H`. Its
//! diagonal blocks, agent by agent, are the Hessians of the agents' local problems. A
//! fixed point of the exchange is a central solution of any kind (minimum or saddle), but it
//! attracts the exchange only where the linearised map has spectral radius below 1: plain
//! Jacobi `-D^{-1} O` (`D` the diagonal blocks, `O` the rest), Gauss-Seidel `-(D + L)^{-1} U`.
//! With `D` positive definite and `H` not (a saddle point of the cost), `D^{-1} H` has a
//! negative eigenvalue `mu` and the Jacobi map the eigenvalue `1 - mu > 1`: no damping
//! `theta` brings `1 - theta mu` below 1.

use nalgebra::DMatrix;

use crate::fixed_time::{Grid, jacobian};
use crate::jacobi::{Central, Jacobi};

/// The curvature of one central solution ([`Curvature::of`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Curvature {
    /// Eigenvalues of the symmetrised reduced Hessian, ascending.
    pub eigenvalues: Vec<f64>,
    /// Those below `-1e-9` times the largest (the saddle's descent directions).
    pub negative: usize,
    /// `||J - J^T|| / ||J||` of the differenced Jacobian (its error; `~1e-10` here).
    pub asymmetry: f64,
    /// Agents whose own block (their local problem's Hessian) has a negative eigenvalue.
    pub indefinite_agents: usize,
    /// The smallest eigenvalue over the agents' own blocks.
    pub smallest_in_a_block: f64,
    /// Spectral radius of the linearised plain exchange ([`exchange_rates`]).
    pub rate_plain: f64,
    /// The same for Gauss-Seidel in `exchange`'s join order.
    pub rate_sequential: f64,
}

impl Curvature {
    /// The curvature of `central` (its composition, solution and start states `x0` at
    /// `grid`), with the agents' blocks as `exchange` splits the central stage vector.
    pub fn of(central: &mut Central, grid: Grid, x0: &[f64], exchange: &Jacobi) -> Self {
        let n = central.u.len();
        let j = DMatrix::from_row_slice(
            n,
            n,
            &jacobian(&mut central.composition, grid, x0, &central.u),
        );
        let asymmetry = (&j - j.transpose()).norm() / j.norm();
        let hessian = (&j + j.transpose()) * 0.5;
        let eigenvalues = sorted_eigenvalues(hessian.clone());
        let largest = eigenvalues.last().map_or(f64::NAN, |v| v.abs());
        let negative = |e: &[f64]| e.iter().filter(|&&v| v < -1e-9 * largest).count();
        let nw = n / grid.stages.max(1);
        let (mut indefinite_agents, mut smallest_in_a_block) = (0, f64::INFINITY);
        let mut order = Vec::with_capacity(n);
        let mut blocks = Vec::new();
        for k in 0..exchange.names().len() {
            let own: Vec<usize> = (0..grid.stages)
                .flat_map(|l| {
                    exchange
                        .central_controls(k)
                        .iter()
                        .map(move |&c| l * nw + c)
                })
                .collect();
            let b = sorted_eigenvalues(hessian.select_rows(&own).select_columns(&own));
            indefinite_agents += usize::from(negative(&b) > 0);
            smallest_in_a_block = smallest_in_a_block.min(b.first().copied().unwrap_or(f64::NAN));
            blocks.push((order.len(), own.len()));
            order.extend(own);
        }
        let (rate_plain, rate_sequential) =
            exchange_rates(&hessian.select_rows(&order).select_columns(&order), &blocks);
        Self {
            negative: negative(&eigenvalues),
            eigenvalues,
            asymmetry,
            indefinite_agents,
            smallest_in_a_block,
            rate_plain,
            rate_sequential,
        }
    }
}

/// Spectral radii of the linearised exchange maps at a solution with Hessian `h` (rows and
/// columns ordered agent by agent, `blocks` their `(start, len)`): every agent's best response
/// to its neighbours' change is `-D_ii^{-1}` times its rows of the off-diagonal part, so plain
/// Jacobi is `-D^{-1} O` and Gauss-Seidel (in agent order) `-(D + L)^{-1} U`. Below 1 the
/// exchange converges near that solution at that rate per round; above 1 it moves away.
pub fn exchange_rates(h: &DMatrix<f64>, blocks: &[(usize, usize)]) -> (f64, f64) {
    let n = h.nrows();
    let owner = |i: usize| blocks.iter().position(|&(s, l)| i >= s && i < s + l);
    let part = |keep: &dyn Fn(usize, usize) -> bool| {
        DMatrix::from_fn(n, n, |i, j| if keep(i, j) { h[(i, j)] } else { 0.0 })
    };
    let diagonal = part(&|i, j| owner(i) == owner(j));
    let lower = part(&|i, j| owner(i) > owner(j));
    let upper = part(&|i, j| owner(i) < owner(j));
    // The map `a^{-1} b`'s largest eigenvalue modulus; NaN if `a` is singular or the Schur
    // iteration does not converge (it never ends on an exact zero matrix without the cap).
    let radius = |a: DMatrix<f64>, b: &DMatrix<f64>| {
        let Some(m) = a.lu().solve(b) else {
            return f64::NAN;
        };
        if m.iter().all(|&v| v == 0.0) {
            return 0.0;
        }
        nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 100 * n.max(10)).map_or(f64::NAN, |s| {
            s.complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max)
        })
    };
    let off = &lower + &upper;
    (
        radius(diagonal.clone(), &off),
        radius(diagonal + lower, &upper),
    )
}

/// The eigenvalues of a symmetric matrix, ascending.
pub fn sorted_eigenvalues(m: DMatrix<f64>) -> Vec<f64> {
    let mut e: Vec<f64> = nalgebra::SymmetricEigen::new(m)
        .eigenvalues
        .iter()
        .copied()
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two agents with one control each, `H = [[2, a], [a, 2]]`: Jacobi's map is
    /// `[[0, -a/2], [-a/2, 0]]` (radius `|a| / 2`), Gauss-Seidel's has the eigenvalues 0 and
    /// `a^2 / 4`.
    fn rates(a: f64) -> (f64, f64) {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, a, a, 2.0]);
        exchange_rates(&h, &[(0, 1), (1, 1)])
    }

    #[test]
    fn rates_of_a_minimum_are_below_one() {
        let (jacobi, seidel) = rates(1.0);
        assert!((jacobi - 0.5).abs() < 1e-12, "{jacobi}");
        assert!((seidel - 0.25).abs() < 1e-12, "{seidel}");
    }

    #[test]
    fn rates_of_a_saddle_exceed_one() {
        // Eigenvalues of H: 2 +- 3, so -1: a saddle with positive diagonal blocks.
        let (jacobi, seidel) = rates(3.0);
        assert!((jacobi - 1.5).abs() < 1e-12, "{jacobi}");
        assert!((seidel - 2.25).abs() < 1e-12, "{seidel}");
        assert_eq!(
            sorted_eigenvalues(DMatrix::from_row_slice(2, 2, &[2.0, 3.0, 3.0, 2.0]))
                .iter()
                .filter(|&&e| e < 0.0)
                .count(),
            1
        );
    }

    #[test]
    fn blocks_of_several_entries_stay_together() {
        // Agent 0 owns entries 0 and 1, agent 1 entry 2; the coupling within agent 0 is part
        // of its own block, so with no coupling between the agents both maps are zero.
        let h = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 3.0]);
        assert_eq!(exchange_rates(&h, &[(0, 2), (2, 1)]), (0.0, 0.0));
    }
}
