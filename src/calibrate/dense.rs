//! Small dense symmetric positive-definite systems (a Gauss–Newton information matrix, one
//! row and column per free parameter) through faer's Cholesky factorisation.

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, Side};

/// Pivots below this fraction of the largest diagonal entry count as zero: the parameter
/// behind them is invisible to the data at working precision.
const SINGULAR: f64 = 1e-12;

/// The Cholesky factor of the symmetric matrix `m`, or `None` where it is not positive
/// definite to working precision.
fn cholesky(m: &[Vec<f64>]) -> Option<faer::linalg::solvers::Llt<f64>> {
    let n = m.len();
    let a = Mat::from_fn(n, n, |i, j| m[i][j]);
    let scale = (0..n).map(|i| m[i][i].abs()).fold(0.0, f64::max);
    let llt = a.llt(Side::Lower).ok()?;
    let l = llt.L();
    let least = (0..n)
        .map(|i| l[(i, i)] * l[(i, i)])
        .fold(f64::INFINITY, f64::min);
    (least > SINGULAR * scale.max(f64::MIN_POSITIVE)).then_some(llt)
}

/// The solution x of m·x = b for a symmetric positive-definite `m`.
pub fn solve(m: &[Vec<f64>], b: &[f64]) -> Option<Vec<f64>> {
    let llt = cholesky(m)?;
    let x = llt.solve(Mat::from_fn(b.len(), 1, |i, _| b[i]));
    Some((0..b.len()).map(|i| x[(i, 0)]).collect())
}

/// The inverse of a symmetric positive-definite `m` (a covariance is that inverse itself).
pub fn inverse(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let inv = cholesky(m)?.inverse();
    Some(
        (0..m.len())
            .map(|i| (0..m.len()).map(|j| inv[(i, j)]).collect())
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::{inverse, solve};

    fn spd() -> Vec<Vec<f64>> {
        vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, 0.2],
            vec![0.5, 0.2, 2.0],
        ]
    }

    #[test]
    fn the_inverse_of_a_spd_matrix_times_it_is_the_identity() {
        let m = spd();
        let inv = inverse(&m).unwrap();
        for (i, row) in m.iter().enumerate() {
            for j in 0..3 {
                let e: f64 = row.iter().zip(&inv).map(|(a, b)| a * b[j]).sum();
                assert!((e - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_solve_reproduces_its_right_hand_side() {
        let m = spd();
        let b = [1.0, -2.0, 0.5];
        let x = solve(&m, &b).unwrap();
        for (row, bi) in m.iter().zip(b) {
            let e: f64 = row.iter().zip(&x).map(|(a, v)| a * v).sum();
            assert!((e - bi).abs() < 1e-12);
        }
    }

    #[test]
    fn a_singular_or_indefinite_matrix_has_neither() {
        let singular = vec![vec![1.0, 2.0], vec![2.0, 4.0]];
        assert!(inverse(&singular).is_none());
        assert!(solve(&singular, &[1.0, 1.0]).is_none());
        // Singular to working precision: a parameter the data see 1e-14 as well as another.
        let nearly = vec![vec![1.0, 0.0], vec![0.0, 1e-14]];
        assert!(inverse(&nearly).is_none());
        let indefinite = vec![vec![1.0, 0.0], vec![0.0, -1.0]];
        assert!(solve(&indefinite, &[1.0, 1.0]).is_none());
    }
}
