//! Standardisation of feature columns: `(x - mean) / scale`, fitted on training rows only.
//!
//! `scale` is the population standard deviation (divide by n, as scikit-learn's `StandardScaler` does). A constant
//! column (standard deviation 0, or below 1e-12 of its mean's magnitude so rounding noise does not blow up) gets
//! scale 1: it carries no information and is left centred at 0 rather than divided by zero.

use serde::{Deserialize, Serialize};

use super::error::ClassifierError;
use super::rows::{check_row, check_rows};

/// Per-column mean and scale learnt from training rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StandardScaler {
    mean: Vec<f64>,
    scale: Vec<f64>,
}

impl StandardScaler {
    pub fn fit(rows: &[Vec<f64>]) -> Result<Self, ClassifierError> {
        let width = check_rows(rows, None)?;
        let n = rows.len() as f64;
        let mut mean = vec![0.0; width];
        for row in rows {
            for (m, &v) in mean.iter_mut().zip(row) {
                *m += v;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        // Two-pass variance: the spectra's features sit in [0, 1] with small spreads, where E[x^2] - E[x]^2 cancels.
        let mut var = vec![0.0; width];
        for row in rows {
            for ((s, &v), &m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (v - m) * (v - m);
            }
        }
        let scale = var
            .iter()
            .zip(&mean)
            .map(|(&s, &m)| {
                let sd = (s / n).sqrt();
                if sd <= 1e-12 * m.abs().max(f64::MIN_POSITIVE) || sd == 0.0 {
                    1.0
                } else {
                    sd
                }
            })
            .collect();
        Ok(Self { mean, scale })
    }

    pub fn n_features(&self) -> usize {
        self.mean.len()
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    pub fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// Standardise one row.
    pub fn transform(&self, row: &[f64]) -> Result<Vec<f64>, ClassifierError> {
        check_row(0, row, self.mean.len())?;
        Ok(row.iter().zip(&self.mean).zip(&self.scale).map(|((&v, &m), &s)| (v - m) / s).collect())
    }

    /// Standardise a batch of rows; an error names the offending row.
    pub fn transform_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, ClassifierError> {
        rows.iter()
            .enumerate()
            .map(|(i, row)| {
                check_row(i, row, self.mean.len())?;
                Ok(row.iter().zip(&self.mean).zip(&self.scale).map(|((&v, &m), &s)| (v - m) / s).collect())
            })
            .collect()
    }

    /// Consistency of a deserialised scaler: equal lengths, finite means, finite positive scales.
    pub(crate) fn is_consistent(&self) -> bool {
        self.mean.len() == self.scale.len()
            && self.mean.iter().all(|m| m.is_finite())
            && self.scale.iter().all(|s| s.is_finite() && *s > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn matches_a_direct_computation_over_many_shapes() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for case in 0..100 {
            let n = rng.random_range(1..40);
            let width = rng.random_range(1..12);
            let rows: Vec<Vec<f64>> =
                (0..n).map(|_| (0..width).map(|_| rng.random_range(-5.0..5.0)).collect()).collect();
            let scaler = StandardScaler::fit(&rows).unwrap();
            for j in 0..width {
                let col: Vec<f64> = rows.iter().map(|r| r[j]).collect();
                let mean = col.iter().sum::<f64>() / n as f64;
                let sd = (col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
                let want_scale = if sd == 0.0 { 1.0 } else { sd };
                assert!((scaler.mean()[j] - mean).abs() < 1e-12, "case {case} n {n} column {j}");
                assert!((scaler.scale()[j] - want_scale).abs() < 1e-12, "case {case} n {n} column {j}");
            }
            let z = scaler.transform_rows(&rows).unwrap();
            if n > 1 {
                for j in 0..width {
                    let m = z.iter().map(|r| r[j]).sum::<f64>() / n as f64;
                    assert!(m.abs() < 1e-9, "case {case} column {j} mean after scaling {m}");
                }
            }
        }
    }

    #[test]
    fn constant_columns_get_scale_one() {
        let rows = vec![vec![0.3, 1.0], vec![0.3, 3.0], vec![0.3, 5.0]];
        let scaler = StandardScaler::fit(&rows).unwrap();
        assert_eq!(scaler.scale()[0], 1.0);
        assert_eq!(scaler.transform(&[0.3, 3.0]).unwrap(), vec![0.0, 0.0]);
        assert_eq!(scaler.transform(&[1.3, 3.0]).unwrap()[0], 1.0);
    }

    #[test]
    fn bad_rows_name_the_row() {
        assert_eq!(StandardScaler::fit(&[]), Err(ClassifierError::NoRows));
        let err = StandardScaler::fit(&[vec![1.0, 2.0], vec![1.0]]).unwrap_err();
        assert_eq!(err, ClassifierError::RowLength { row: 1, got: 1, expected: 2 });
        let err = StandardScaler::fit(&[vec![1.0, f64::NAN]]).unwrap_err();
        assert!(matches!(err, ClassifierError::NonFinite { row: 0, column: 1, .. }));
        let scaler = StandardScaler::fit(&[vec![1.0, 2.0]]).unwrap();
        assert!(scaler.transform(&[1.0]).is_err());
    }
}
