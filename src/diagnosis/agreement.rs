//! The members' agreement, beside the scores: the share of an ensemble's members whose own most probable class is
//! the ensemble's answer (the class of highest mean probability), in [1 / members, 1]; 1 for a one-member model.
//! For a window each member's answer is its probabilities' most probable class; for a record, that of its
//! probabilities' mean over the record's windows, as the record's own answer is.

use super::evidence::add_to_mean;

/// Index of the most probable class, the first on an exact tie (as [`crate::classifier::Diagnosis`] chooses).
fn most_probable(p: &[f64]) -> usize {
    (1..p.len()).fold(0, |best, k| if p[k] > p[best] { k } else { best })
}

/// The share of `members` (one probability row each) whose most probable class is that of `mean`.
pub(super) fn agreement(mean: &[f64], members: &[Vec<f64>]) -> f64 {
    if members.is_empty() {
        return 1.0;
    }
    let answer = most_probable(mean);
    let agreeing = members.iter().filter(|p| most_probable(p) == answer).count();
    agreeing as f64 / members.len() as f64
}

/// Every member's mean probabilities over a record's windows, summed in window order.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct MemberMeans {
    means: Vec<Vec<f64>>,
    count: usize,
}

impl MemberMeans {
    /// For `members` members of `classes` classes, over `count` windows.
    pub(super) fn new(members: usize, classes: usize, count: usize) -> Self {
        Self { means: vec![vec![0.0; classes]; members], count }
    }

    /// Add one window's per-member probabilities.
    pub(super) fn add(&mut self, members: &[Vec<f64>]) {
        for (mean, p) in self.means.iter_mut().zip(members) {
            add_to_mean(mean, p, self.count);
        }
    }

    /// The record's agreement with the record's mean probabilities `mean`.
    pub(super) fn agreement(&self, mean: &[f64]) -> f64 {
        agreement(mean, &self.means)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreement_counts_the_members_whose_answer_is_the_ensembles() {
        let members = vec![vec![0.7, 0.2, 0.1], vec![0.4, 0.5, 0.1], vec![0.6, 0.3, 0.1]];
        let mean: Vec<f64> = (0..3).map(|k| members.iter().map(|m| m[k]).sum::<f64>() / 3.0).collect();
        assert!((agreement(&mean, &members) - 2.0 / 3.0).abs() < 1e-15);
        assert_eq!(agreement(&[0.2, 0.8], &[vec![0.2, 0.8]]), 1.0);
        // A tie goes to the first class, for the ensemble and for each member alike.
        assert_eq!(agreement(&[0.5, 0.5], &[vec![0.5, 0.5], vec![0.4, 0.6]]), 0.5);
    }

    #[test]
    fn the_record_agreement_is_that_of_each_members_mean_over_windows() {
        let mut means = MemberMeans::new(2, 2, 2);
        // Member 1 says class 0 on both windows; member 2 says class 1 once strongly and class 0 once weakly.
        means.add(&[vec![0.6, 0.4], vec![0.1, 0.9]]);
        means.add(&[vec![0.6, 0.4], vec![0.55, 0.45]]);
        assert_eq!(means.agreement(&[0.6, 0.4]), 0.5);
        assert_eq!(means.agreement(&[0.4, 0.6]), 0.5);
        let single = MemberMeans::new(1, 2, 1);
        assert_eq!(single.agreement(&[0.0, 0.0]), 1.0);
    }
}
