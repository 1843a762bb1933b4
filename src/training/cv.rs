//! Leave-one-group-out cross-validation: each fold holds out every sample of one group.

use super::TrainingError;

/// One fold: the group held out, the indices trained on and the indices validated on (both ascending).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fold<G> {
    pub held_out: G,
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
}

/// One fold per distinct group, in ascending group order.
pub fn leave_one_group_out<G: Ord + Clone>(groups: &[G]) -> Result<Vec<Fold<G>>, TrainingError> {
    let mut distinct: Vec<G> = groups.to_vec();
    distinct.sort();
    distinct.dedup();
    if distinct.len() < 2 {
        return Err(TrainingError::TooFewGroups { groups: distinct.len() });
    }
    Ok(distinct
        .into_iter()
        .map(|held_out| {
            let (validation, train): (Vec<usize>, Vec<usize>) = (0..groups.len()).partition(|&i| groups[i] == held_out);
            Fold { held_out, train, validation }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn no_group_on_both_sides_and_every_sample_validated_once(groups in prop::collection::vec(0u8..8, 0..200)) {
            let distinct = { let mut d = groups.clone(); d.sort(); d.dedup(); d.len() };
            match leave_one_group_out(&groups) {
                Err(TrainingError::TooFewGroups { groups: g }) => prop_assert!(distinct < 2 && g == distinct),
                Err(e) => prop_assert!(false, "{e}"),
                Ok(folds) => {
                    prop_assert_eq!(folds.len(), distinct);
                    let mut validated = vec![0usize; groups.len()];
                    for fold in &folds {
                        prop_assert!(fold.validation.iter().all(|&i| groups[i] == fold.held_out));
                        prop_assert!(fold.train.iter().all(|&i| groups[i] != fold.held_out));
                        prop_assert_eq!(fold.train.len() + fold.validation.len(), groups.len());
                        for &i in &fold.validation {
                            validated[i] += 1;
                        }
                    }
                    prop_assert!(validated.iter().all(|&n| n == 1), "{:?}", validated);
                }
            }
        }
    }

    #[test]
    fn folds_follow_group_order() {
        let folds = leave_one_group_out(&["b", "a", "b", "c"]).unwrap();
        let held: Vec<&str> = folds.iter().map(|f| f.held_out).collect();
        assert_eq!(held, ["a", "b", "c"]);
        assert_eq!(folds[1].validation, vec![0, 2]);
        assert_eq!(folds[1].train, vec![1, 3]);
    }
}
