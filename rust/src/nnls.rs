//! Non-negative least squares (Lawson & Hanson 1974, chapter 23): `min |A x - b|` with `x >= 0`.
//!
//! The passive set never holds more columns than there are rows (12 for the scorer), so each
//! inner least-squares solve is a tiny Cholesky factorisation of the passive columns' normal
//! equations, with an SVD fallback when they are (nearly) dependent.
//!
//! The scorer asks, frame after frame, whether non-negative contact forces can produce a
//! required wrench: a 12-row system with a few hundred columns. [`nnls`] solves one;
//! [`nnls_batch`] solves many on the engine's thread pool.

use nalgebra::{DMatrix, DVector};

use crate::error::GeomError;
use crate::math::Real;
use crate::parallel::map_indices;

/// The solution of one NNLS problem.
#[derive(Debug, Clone, PartialEq)]
pub struct NnlsSolution {
    /// The non-negative minimiser.
    pub x: Vec<Real>,
    /// `|A x - b|` at the minimiser.
    pub residual: Real,
}

/// Solves `min |A x - b|, x >= 0` for a dense `A` given column-major (`rows x cols`).
///
/// # Errors
/// [`GeomError::LengthMismatch`] when the slices do not match the sizes,
/// [`GeomError::NonFiniteInput`] for NaN or inf.
pub fn nnls(a: &[Real], b: &[Real], rows: usize, cols: usize) -> Result<NnlsSolution, GeomError> {
    if a.len() != rows * cols {
        return Err(GeomError::LengthMismatch {
            name: "A",
            expected: rows * cols,
            actual: a.len(),
        });
    }
    if b.len() != rows {
        return Err(GeomError::LengthMismatch {
            name: "b",
            expected: rows,
            actual: b.len(),
        });
    }
    if let Some(index) = a.iter().chain(b).position(|v| !v.is_finite()) {
        return Err(GeomError::NonFiniteInput {
            name: "A or b",
            index,
        });
    }
    Ok(solve(
        &DMatrix::from_column_slice(rows, cols, a),
        &DVector::from_column_slice(b),
    ))
}

/// Solves many NNLS problems of the same row count: problem `k` is the first `cols[k]` columns
/// of `a[k]` (each `rows x max_cols`, column-major, padded) against `b[k]`.
///
/// # Errors
/// As [`nnls`], [`GeomError::BadParameter`] when a column count exceeds `max_cols`, and
/// [`GeomError::OutOfMemory`] when the solutions do not fit in memory.
pub fn nnls_batch(
    a: &[Real],
    b: &[Real],
    cols: &[usize],
    rows: usize,
    max_cols: usize,
) -> Result<Vec<NnlsSolution>, GeomError> {
    let problems = cols.len();
    if a.len() != problems * rows * max_cols {
        return Err(GeomError::LengthMismatch {
            name: "A",
            expected: problems * rows * max_cols,
            actual: a.len(),
        });
    }
    if b.len() != problems * rows {
        return Err(GeomError::LengthMismatch {
            name: "b",
            expected: problems * rows,
            actual: b.len(),
        });
    }
    if let Some(&n) = cols.iter().find(|&&n| n > max_cols) {
        return Err(GeomError::BadParameter {
            name: "cols",
            expected: "at most the padded column count",
            value: n as f64,
        });
    }
    if let Some(index) = a.iter().chain(b).position(|v| !v.is_finite()) {
        return Err(GeomError::NonFiniteInput {
            name: "A or b",
            index,
        });
    }
    map_indices(problems, |k| {
        let block = &a[k * rows * max_cols..(k * rows * max_cols + rows * cols[k])];
        solve(
            &DMatrix::from_column_slice(rows, cols[k], block),
            &DVector::from_column_slice(&b[k * rows..(k + 1) * rows]),
        )
    })
}

fn solve(a: &DMatrix<Real>, b: &DVector<Real>) -> NnlsSolution {
    let (rows, cols) = a.shape();
    let mut x = DVector::zeros(cols);
    if cols == 0 || rows == 0 {
        return NnlsSolution {
            x: x.as_slice().to_vec(),
            residual: b.norm(),
        };
    }
    let tolerance = 10.0 * Real::EPSILON * a.abs().column_sum().max() * rows.max(cols) as Real;
    let mut passive = vec![false; cols];
    // Columns that were just tried and could not enter the passive set (s_j <= 0 at once, a
    // numerical tie with dependent columns): skipped until the passive set changes, which stops
    // Lawson-Hanson from cycling on them.
    let mut rejected = vec![false; cols];
    let mut w = a.tr_mul(b);
    let mut iterations = 0;
    let max_iterations = 3 * cols.max(10);
    while iterations <= max_iterations {
        // The most promising column not yet in the passive set.
        let candidate = (0..cols)
            .filter(|&j| !passive[j] && !rejected[j] && w[j] > tolerance)
            .max_by(|&i, &j| w[i].total_cmp(&w[j]));
        let Some(j) = candidate else { break };
        passive[j] = true;
        loop {
            iterations += 1;
            let s = least_squares_on(a, b, &passive);
            if (0..cols).all(|k| !passive[k] || s[k] > tolerance) || iterations > max_iterations {
                x = s.map(|v| v.max(0.0));
                break;
            }
            // Step from x toward s until the first passive variable would turn negative.
            let alpha = (0..cols)
                .filter(|&k| passive[k] && s[k] <= tolerance)
                .map(|k| x[k] / (x[k] - s[k]))
                .fold(Real::INFINITY, Real::min);
            x += (&s - &x) * alpha;
            for k in 0..cols {
                if passive[k] && x[k] <= tolerance {
                    passive[k] = false;
                    x[k] = 0.0;
                }
            }
        }
        if passive[j] {
            rejected.fill(false);
        } else {
            rejected[j] = true;
        }
        w = a.tr_mul(&(b - a * &x));
    }
    let residual = (a * &x - b).norm();
    NnlsSolution {
        x: x.as_slice().to_vec(),
        residual,
    }
}

/// Unconstrained least squares over the passive columns (zeros elsewhere): Cholesky on the
/// normal equations, or an SVD of the columns when they are (nearly) dependent.
fn least_squares_on(a: &DMatrix<Real>, b: &DVector<Real>, passive: &[bool]) -> DVector<Real> {
    let ids: Vec<usize> = (0..passive.len()).filter(|&k| passive[k]).collect();
    let columns = a.select_columns(&ids);
    let normal = columns.tr_mul(&columns);
    // Cholesky squares the condition number: trust it only when its pivots are well away from
    // zero (opposite hinge forces, for one, make columns exactly dependent).
    let well_conditioned = |l: &DMatrix<Real>| {
        let diagonal = l.diagonal();
        let (lo, hi) = (diagonal.min(), diagonal.max());
        lo > 0.0 && lo * lo > 1e-10 * hi * hi
    };
    let solution = match normal.cholesky() {
        Some(chol) if ids.len() <= a.nrows() && well_conditioned(&chol.l()) => {
            chol.solve(&columns.tr_mul(b))
        }
        _ => columns
            .svd(true, true)
            .solve(b, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(ids.len())),
    };
    let mut out = DVector::zeros(passive.len());
    for (k, &id) in ids.iter().enumerate() {
        out[id] = solution[k];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_interior_solution_is_the_least_squares_one() {
        // b is a positive combination of the columns: residual 0, x exact.
        let a = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0]; // columns (1,0), (0,1), (1,1)
        let s = nnls(&a, &[2.0, 3.0], 2, 3).unwrap();
        assert!(s.residual < 1e-12);
        assert!(s.x.iter().all(|&v| v >= 0.0));
    }

    #[test]
    fn a_wrench_outside_the_cone_leaves_a_residual() {
        // Only pushes along +x and +y: asking for -x leaves all of it.
        let a = [1.0, 0.0, 0.0, 1.0];
        let s = nnls(&a, &[-1.0, 0.5], 2, 2).unwrap();
        assert!((s.residual - 1.0).abs() < 1e-12);
        assert!((s.x[1] - 0.5).abs() < 1e-12 && s.x[0] == 0.0);
    }
}
