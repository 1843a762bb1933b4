//! The fitted pipeline: encoder -> scaler -> SVM, and its answer for one spectrum.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::error::ClassifierError;
use super::rows::check_rows;
use super::scaler::StandardScaler;
use super::svm::{Classifier, SvmModel, SvmValidParams};
use crate::bearing::CharacteristicOrders;
use crate::domain::FaultLabel;
use crate::dsp::EnvelopeSpectrum;
use crate::features::{BandValidParams, EncoderValidParams, LineParams};

/// The diagnosis of one envelope spectrum.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Diagnosis {
    /// The most probable class (the first in class order on an exact tie).
    pub label: FaultLabel,
    /// Every class the model knows with its probability (a JSON object keyed by label, in class order); they sum
    /// to 1.
    pub scores: BTreeMap<FaultLabel, f64>,
}

impl Diagnosis {
    /// The answer for class probabilities `p` in `classes` order: the first class of highest probability.
    pub fn from_probabilities(classes: &[FaultLabel], p: &[f64]) -> Self {
        let mut best = 0;
        for i in 1..p.len() {
            if p[i] > p[best] {
                best = i;
            }
        }
        Diagnosis { label: classes[best], scores: classes.iter().copied().zip(p.iter().copied()).collect() }
    }

    /// The probability given to one class (0 when the model does not know it).
    pub fn score(&self, label: FaultLabel) -> f64 {
        self.scores.get(&label).copied().unwrap_or(0.0)
    }
}

/// Encoder, scaler and SVM fitted together.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pipeline {
    encoder: EncoderValidParams,
    scaler: StandardScaler,
    svm: SvmModel,
}

/// The payload of model files of format version 1, written before the encoder could be a line encoder: the same
/// fields with a band encoder in place of [`EncoderValidParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct PipelineV1 {
    encoder: BandValidParams,
    scaler: StandardScaler,
    svm: SvmModel,
}

impl From<PipelineV1> for Pipeline {
    fn from(p: PipelineV1) -> Self {
        Self { encoder: EncoderValidParams::Bands(p.encoder), scaler: p.scaler, svm: p.svm }
    }
}

/// The payload of model files of format version 2, written before the line encoder could leave out the shaft
/// lines: the same fields, with line-encoder settings that always read them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct PipelineV2 {
    encoder: EncoderV2,
    scaler: StandardScaler,
    svm: SvmModel,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum EncoderV2 {
    Bands(BandValidParams),
    Lines(LineParamsV2),
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct LineParamsV2 {
    orders: CharacteristicOrders,
    harmonics: usize,
    tolerance: f64,
    background_orders: f64,
}

impl TryFrom<PipelineV2> for Pipeline {
    type Error = ClassifierError;
    fn try_from(p: PipelineV2) -> Result<Self, Self::Error> {
        let encoder = match p.encoder {
            EncoderV2::Bands(e) => EncoderValidParams::Bands(e),
            EncoderV2::Lines(l) => EncoderValidParams::Lines(
                LineParams::new(l.orders, l.harmonics, l.tolerance, l.background_orders).check()?,
            ),
        };
        Ok(Self { encoder, scaler: p.scaler, svm: p.svm })
    }
}

impl Pipeline {
    /// The version-2 payload of a pipeline whose line encoder reads the shaft lines (tests of reading old files).
    #[cfg(test)]
    pub(crate) fn to_v2(&self) -> Option<PipelineV2> {
        let encoder = match self.encoder {
            EncoderValidParams::Bands(e) => EncoderV2::Bands(e),
            EncoderValidParams::Lines(e) => {
                let p = e.params();
                if !p.shaft_lines {
                    return None;
                }
                EncoderV2::Lines(LineParamsV2 {
                    orders: p.orders,
                    harmonics: p.harmonics,
                    tolerance: p.tolerance,
                    background_orders: p.background_orders,
                })
            }
        };
        Some(PipelineV2 { encoder, scaler: self.scaler.clone(), svm: self.svm.clone() })
    }

    /// The version-1 payload of a band-encoder pipeline (tests of reading old files).
    #[cfg(test)]
    pub(crate) fn to_v1(&self) -> Option<PipelineV1> {
        match self.encoder {
            EncoderValidParams::Bands(encoder) => {
                Some(PipelineV1 { encoder, scaler: self.scaler.clone(), svm: self.svm.clone() })
            }
            EncoderValidParams::Lines(_) => None,
        }
    }

    /// Fit the scaler and the SVM on encoded feature rows of the training data.
    pub fn fit_features(
        encoder: impl Into<EncoderValidParams>,
        svm: &SvmValidParams,
        rows: &[Vec<f64>],
        labels: &[FaultLabel],
    ) -> Result<Self, ClassifierError> {
        let encoder = encoder.into();
        check_rows(rows, Some(encoder.n_features()))?;
        let scaler = StandardScaler::fit(rows)?;
        let scaled = scaler.transform_rows(rows)?;
        let svm = svm.fit(&scaled, labels)?;
        Ok(Self { encoder, scaler, svm })
    }

    /// Encode the spectra, then fit as [`Pipeline::fit_features`].
    pub fn fit(
        encoder: impl Into<EncoderValidParams>,
        svm: &SvmValidParams,
        spectra: &[EnvelopeSpectrum],
        labels: &[FaultLabel],
    ) -> Result<Self, ClassifierError> {
        let encoder = encoder.into();
        let rows =
            spectra.iter().map(|s| Ok(encoder.encode(s)?.features)).collect::<Result<Vec<_>, ClassifierError>>()?;
        Self::fit_features(encoder, svm, &rows, labels)
    }

    pub fn encoder(&self) -> &EncoderValidParams {
        &self.encoder
    }

    pub fn scaler(&self) -> &StandardScaler {
        &self.scaler
    }

    pub fn svm(&self) -> &SvmModel {
        &self.svm
    }

    pub fn classes(&self) -> &[FaultLabel] {
        self.svm.classes()
    }

    /// Whether the parts fit together: scaler and SVM widths equal the encoder's N, parts internally consistent.
    pub(crate) fn is_consistent(&self) -> bool {
        self.scaler.is_consistent()
            && self.svm.is_consistent()
            && self.scaler.n_features() == self.encoder.n_features()
            && self.svm.n_features() == self.encoder.n_features()
    }

    /// Probabilities for one unscaled feature row (the encoder's output).
    pub fn predict_proba_features(&self, features: &[f64]) -> Result<Vec<f64>, ClassifierError> {
        self.svm.predict_proba(&self.scaler.transform(features)?)
    }

    pub fn predict_features(&self, features: &[f64]) -> Result<Diagnosis, ClassifierError> {
        let p = self.predict_proba_features(features)?;
        Ok(Diagnosis::from_probabilities(self.classes(), &p))
    }

    /// Diagnose batch of unscaled feature rows; an error names the row.
    pub fn predict_features_rows(&self, rows: &[Vec<f64>]) -> Result<Vec<Diagnosis>, ClassifierError> {
        let scaled = self.scaler.transform_rows(rows)?;
        let probabilities = self.svm.predict_proba_rows(&scaled)?;
        Ok(probabilities.iter().map(|p| Diagnosis::from_probabilities(self.classes(), p)).collect())
    }

    /// Diagnose one envelope spectrum.
    pub fn predict(&self, spectrum: &EnvelopeSpectrum) -> Result<Diagnosis, ClassifierError> {
        self.predict_features(&self.encoder.encode(spectrum)?.features)
    }

    pub fn predict_batch(&self, spectra: &[EnvelopeSpectrum]) -> Result<Vec<Diagnosis>, ClassifierError> {
        spectra.iter().map(|s| self.predict(s)).collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::classifier::SvmParams;
    use crate::features::BandParams;
    use rand::{Rng, SeedableRng};

    /// A seeded spectrum with a line (and its harmonics) at `fault_order`, or only noise for `None`.
    pub(crate) fn synthetic_spectrum(fault_order: Option<f64>, rng: &mut impl Rng) -> EnvelopeSpectrum {
        let shaft_hz = 25.0;
        let frequency_step_hz = 1.0; // order step 0.04
        let bins = 401; // orders 0..=16
        let mut amplitude: Vec<f64> = (0..bins).map(|_| rng.random_range(0.0..0.2)).collect();
        if let Some(order) = fault_order {
            for harmonic in 1..=3 {
                let bin = (order * harmonic as f64 * shaft_hz / frequency_step_hz).round() as usize;
                if bin < bins {
                    amplitude[bin] += rng.random_range(0.8..1.2) / harmonic as f64;
                }
            }
        }
        let min = amplitude.iter().copied().fold(f64::INFINITY, f64::min);
        let max = amplitude.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let normalised = amplitude.iter().map(|a| (a - min) / max).collect();
        EnvelopeSpectrum { frequency_step_hz, shaft_hz, amplitude, normalised, band: None }
    }

    pub(crate) const FAULT_ORDERS: [(FaultLabel, Option<f64>); 4] = [
        (FaultLabel::Healthy, None),
        (FaultLabel::OuterRace, Some(3.05)),
        (FaultLabel::InnerRace, Some(4.95)),
        (FaultLabel::Ball, Some(3.99)),
    ];

    pub(crate) fn synthetic_set(per_class: usize, seed: u64) -> (Vec<EnvelopeSpectrum>, Vec<FaultLabel>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut spectra = Vec::new();
        let mut labels = Vec::new();
        for _ in 0..per_class {
            for (label, order) in FAULT_ORDERS {
                spectra.push(synthetic_spectrum(order, &mut rng));
                labels.push(label);
            }
        }
        (spectra, labels)
    }

    pub(crate) fn fitted(seed: u64) -> Pipeline {
        let (spectra, labels) = synthetic_set(15, seed);
        let encoder = BandParams::new(0.3, 50, 0.0).check().unwrap();
        let svm = SvmParams::default().check().unwrap();
        Pipeline::fit(encoder, &svm, &spectra, &labels).unwrap()
    }

    #[test]
    fn a_separable_synthetic_problem_is_learnt_perfectly() {
        let pipeline = fitted(1);
        assert_eq!(pipeline.classes(), &FaultLabel::ALL[..]);
        let (test, labels) = synthetic_set(10, 99);
        let diagnoses = pipeline.predict_batch(&test).unwrap();
        for (i, (d, label)) in diagnoses.iter().zip(&labels).enumerate() {
            assert_eq!(d.label, *label, "spectrum {i}: {d:?}");
            let total: f64 = d.scores.values().sum();
            assert!((total - 1.0).abs() < 1e-12, "spectrum {i}: sum {total}");
        }
    }

    #[test]
    fn a_diagnosis_reads_as_json_keyed_by_label() {
        let d = Diagnosis::from_probabilities(&[FaultLabel::Healthy, FaultLabel::InnerRace], &[0.25, 0.75]);
        assert_eq!(d.label, FaultLabel::InnerRace);
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(json, r#"{"label":"inner_race","scores":{"healthy":0.25,"inner_race":0.75}}"#);
        assert_eq!(serde_json::from_str::<Diagnosis>(&json).unwrap(), d);
        assert_eq!(d.score(FaultLabel::Ball), 0.0);
    }

    #[test]
    fn batch_and_single_predictions_agree() {
        let pipeline = fitted(2);
        let (test, _) = synthetic_set(3, 7);
        let rows: Vec<Vec<f64>> = test.iter().map(|s| pipeline.encoder().encode(s).unwrap().features).collect();
        let batch = pipeline.predict_features_rows(&rows).unwrap();
        for (i, s) in test.iter().enumerate() {
            assert_eq!(pipeline.predict(s).unwrap(), batch[i], "spectrum {i}");
        }
    }

    #[test]
    fn a_spectrum_too_short_for_the_encoder_is_an_error() {
        let pipeline = fitted(3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut s = synthetic_spectrum(None, &mut rng);
        s.amplitude.truncate(100);
        s.normalised.truncate(100);
        assert!(matches!(pipeline.predict(&s), Err(ClassifierError::Feature(_))));
    }
}
