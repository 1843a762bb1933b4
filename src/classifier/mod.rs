//! The diagnosis pipeline: envelope spectrum -> encoder -> standard scaler -> SVM with per-class probabilities.
//!
//! Conventions:
//! - a feature row is the encoder's output for one envelope spectrum, `n_features` values in the encoder's order;
//! - classes are [`FaultLabel`]s, always listed in `FaultLabel` order (healthy, outer_race, inner_race, ball) and
//!   only those present in the training data; every probability vector is in that order and sums to 1;
//! - the scaler is fitted on training rows only and is part of the fitted pipeline, so prediction applies exactly
//!   the transform the SVM was trained on.
//!
//! Settings: [`SvmParams`] -> `check()` -> [`SvmValidParams`] -> `fit` -> [`SvmModel`]. The submodules (`error`,
//! `rows`, `scaler`, `svm`, `pipeline`) use only each other, never this module.
//!
//! [`FaultLabel`]: crate::domain::FaultLabel

mod error;
mod pipeline;
mod rows;
mod scaler;
mod svm;

pub use error::ClassifierError;
pub use pipeline::{Diagnosis, Pipeline};
pub(crate) use pipeline::{PipelineV1, PipelineV2};
pub use scaler::StandardScaler;
pub use svm::{Classifier, SvmKernel, SvmModel, SvmParams, SvmValidParams};

/// Seeded synthetic spectra and small fitted pipelines for other modules' tests.
#[cfg(test)]
pub(crate) mod pipeline_test_support {
    pub(crate) use super::pipeline::tests::synthetic_set as set;

    /// A pipeline fitted on 3 spectra per class: a model file of a few KB.
    pub(crate) fn fitted_small() -> super::Pipeline {
        let (spectra, labels) = set(3, 4);
        let encoder = crate::features::BandParams::new(0.3, 50, 0.0).check().unwrap();
        let svm = super::SvmParams::default().check().unwrap();
        super::Pipeline::fit(encoder, &svm, &spectra, &labels).unwrap()
    }
}
