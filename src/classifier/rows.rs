//! The checks every batch of feature rows passes before a fit or a prediction.

use super::error::ClassifierError;

/// Check a batch of rows: non-empty, one length, finite.
pub(super) fn check_rows(rows: &[Vec<f64>], expected: Option<usize>) -> Result<usize, ClassifierError> {
    let first = rows.first().ok_or(ClassifierError::NoRows)?;
    let width = expected.unwrap_or(first.len());
    for (row, values) in rows.iter().enumerate() {
        check_row(row, values, width)?;
    }
    Ok(width)
}

pub(super) fn check_row(row: usize, values: &[f64], expected: usize) -> Result<(), ClassifierError> {
    if values.len() != expected {
        return Err(ClassifierError::RowLength { row, got: values.len(), expected });
    }
    if let Some((column, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(ClassifierError::NonFinite { row, column, value });
    }
    Ok(())
}
