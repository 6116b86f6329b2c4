//! Limits of single states and controls read off a component's inequality blocks.
//!
//! An inequality row `c(x, u) <= 0` whose value depends on exactly one input `v` (a box limit
//! written in any form: `u <= 1`, `u * u <= 1`, `-u <= 2`, `sq(u) <= sq(umax)`) bounds that
//! input to an interval. The row's inputs are found by probing: the row is evaluated at the
//! recorded operating point and with each input moved by a small and a large step; a row that
//! changes with one input only is a limit. The interval is the feasible stretch around the
//! operating point (or around the feasible point nearest to it), found on a logarithmic grid
//! of values up to 1e4 and refined by bisection. Rows over several inputs (a distance, a cone)
//! are not limits of one signal; they appear among the constraint values instead.

use denmpc::component::{Component, Point};

/// An interval `lo <= v <= hi`; an open side is `None`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// Lower limit.
    pub lo: Option<f64>,
    /// Upper limit.
    pub hi: Option<f64>,
}

impl Bound {
    /// The intersection of two intervals.
    pub fn and(self, other: Bound) -> Bound {
        let pick = |a: Option<f64>, b: Option<f64>, f: fn(f64, f64) -> f64| match (a, b) {
            (Some(a), Some(b)) => Some(f(a, b)),
            (a, b) => a.or(b),
        };
        Bound {
            lo: pick(self.lo, other.lo, f64::max),
            hi: pick(self.hi, other.hi, f64::min),
        }
    }
}

/// Which input of a side a limit bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    /// State `k` of the side.
    State(usize),
    /// Control `k` of the side.
    Control(usize),
}

/// The limits the inequality rows of a single-sided component (an agent or a constraint)
/// impose on single inputs, at parameters `p` around the operating point `(x, u)` (the side's
/// states and controls in its order). Several rows on one input are intersected.
pub fn derive(component: &dyn Component, p: &[f64], x: &[f64], u: &[f64]) -> Vec<(Input, Bound)> {
    let info = component.info();
    if info.n_in == 0 || info.sides.len() != 1 {
        return Vec::new();
    }
    let (nx, nu) = (x.len(), u.len());
    let mut cin = vec![0.0; info.n_in];
    let mut ceq = vec![0.0; info.n_eq];
    let mut eval = |xv: &[f64], uv: &[f64], cin: &mut Vec<f64>| {
        cin.fill(f64::NAN);
        component.residuals(
            &Point {
                t: 0.0,
                x: [xv, &[]],
                u: [uv, &[]],
                p,
            },
            &mut ceq,
            cin,
        );
    };
    let base = |x: &[f64], u: &[f64]| -> Vec<f64> { x.iter().chain(u).copied().collect() };
    let point = base(x, u);
    let split = |v: &[f64]| (v[..nx].to_vec(), v[nx..].to_vec());
    let mut c0 = cin.clone();
    eval(x, u, &mut c0);
    // deps[row] = the inputs the row changes with.
    let mut deps: Vec<Vec<usize>> = vec![Vec::new(); info.n_in];
    for i in 0..nx + nu {
        for step in [1e-3 * (1.0 + point[i].abs()), 0.37 * (1.0 + point[i].abs())] {
            let mut v = point.clone();
            v[i] += step;
            let (xv, uv) = split(&v);
            eval(&xv, &uv, &mut cin);
            for (r, (c, b)) in cin.iter().zip(&c0).enumerate() {
                let moved = (c - b).abs() > 1e-9 * (1.0 + b.abs()) || c.is_nan() != b.is_nan();
                if moved && !deps[r].contains(&i) {
                    deps[r].push(i);
                }
            }
        }
    }
    let mut out: Vec<(Input, Bound)> = Vec::new();
    for (r, d) in deps.iter().enumerate() {
        let [i] = d[..] else { continue };
        let mut row = |v: f64| {
            let mut pt = point.clone();
            pt[i] = v;
            let (xv, uv) = split(&pt);
            eval(&xv, &uv, &mut cin);
            cin[r]
        };
        let Some(bound) = interval(&mut row, point[i]) else {
            continue;
        };
        let input = if i < nx {
            Input::State(i)
        } else {
            Input::Control(i - nx)
        };
        match out.iter_mut().find(|(k, _)| *k == input) {
            Some((_, b)) => *b = b.and(bound),
            None => out.push((input, bound)),
        }
    }
    out
}

/// The feasible interval `{v : c(v) <= 0}` around `v0` (or around the feasible grid value
/// nearest to it), `None` if no grid value is feasible or neither side is bounded.
fn interval(c: &mut dyn FnMut(f64) -> f64, v0: f64) -> Option<Bound> {
    let mut grid: Vec<f64> = vec![0.0, v0];
    for e in -12..=16 {
        let m = 10f64.powf(f64::from(e) / 4.0);
        grid.push(m);
        grid.push(-m);
    }
    grid.retain(|v| v.is_finite());
    grid.sort_unstable_by(f64::total_cmp);
    grid.dedup();
    let feasible: Vec<bool> = grid.iter().map(|&v| c(v) <= 0.0).collect();
    let start = (0..grid.len())
        .filter(|&k| feasible[k])
        .min_by(|&a, &b| (grid[a] - v0).abs().total_cmp(&(grid[b] - v0).abs()))?;
    let mut bisect = |mut inside: f64, mut outside: f64| {
        for _ in 0..80 {
            let mid = 0.5 * (inside + outside);
            if c(mid) <= 0.0 {
                inside = mid;
            } else {
                outside = mid;
            }
        }
        0.5 * (inside + outside)
    };
    let hi = (start + 1..grid.len())
        .find(|&k| !feasible[k])
        .map(|k| bisect(grid[k - 1], grid[k]));
    let lo = (0..start)
        .rev()
        .find(|&k| !feasible[k])
        .map(|k| bisect(grid[k + 1], grid[k]));
    (lo.is_some() || hi.is_some()).then_some(Bound { lo, hi })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn intervals_of_box_limits() {
        let b = interval(&mut |u| u * u - 1.0, 0.3).unwrap();
        assert!(close(b.lo, -1.0) && close(b.hi, 1.0), "{b:?}");
        let b = interval(&mut |u| u - 2.5, 0.0).unwrap();
        assert!(b.lo.is_none() && close(b.hi, 2.5), "{b:?}");
        let b = interval(&mut |u| 0.5 - u, 3.0).unwrap();
        assert!(close(b.lo, 0.5) && b.hi.is_none(), "{b:?}");
        // Infeasible at the operating point: the nearest feasible stretch.
        let b = interval(&mut |u| (u - 10.0).powi(2) - 1.0, 0.0).unwrap();
        assert!(close(b.lo, 9.0) && close(b.hi, 11.0), "{b:?}");
        assert!(interval(&mut |_| 1.0, 0.0).is_none());
        assert!(interval(&mut |_| -1.0, 0.0).is_none());
    }

    #[test]
    fn bounds_intersect() {
        let a = Bound {
            lo: Some(-1.0),
            hi: None,
        };
        let b = Bound {
            lo: Some(-2.0),
            hi: Some(3.0),
        };
        assert_eq!(
            a.and(b),
            Bound {
                lo: Some(-1.0),
                hi: Some(3.0)
            }
        );
    }
}
