//! Step 3, one window through the model: its envelope spectrum (demodulated in the model's band), its features and
//! the model's probabilities for them (every member's and their mean); on request also the window's shaft speed,
//! from the forward transform the envelope spectrum starts with.

use std::ops::Range;

use num_complex::Complex64;

use super::error::DiagnosisError;
use super::speed::SpeedSearch;
use crate::domain::{SampleRate, ShaftSpeed};
use crate::dsp::{EnvelopeSpectrum, EnvelopeWorkspace, SpeedEstimate};
use crate::features::{EncodedFeatures, FeatureError};
use crate::model_file::ModelFile;

/// What the model made of one window.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct WindowAnalysis {
    pub(super) index: usize,
    pub(super) start_s: f64,
    pub(super) spectrum: EnvelopeSpectrum,
    pub(super) encoded: EncodedFeatures,
    /// One per class of the model, in its class order: the members' mean.
    pub(super) probabilities: Vec<f64>,
    /// Each member's probabilities, in member order.
    pub(super) member_probabilities: Vec<Vec<f64>>,
}

/// Analyses the windows of one record, reusing one workspace.
#[derive(Debug)]
pub(super) struct WindowAnalyser<'a> {
    model: &'a ModelFile,
    samples: &'a [f64],
    sample_rate: SampleRate,
    shaft: ShaftSpeed,
    /// The window length asked for, named by a "too short" error.
    window_s: f64,
    /// The highest order the encoder reads on a whole window, named by a "too short" error.
    needed_order: f64,
    workspace: EnvelopeWorkspace,
    /// When set, each window's speed is estimated from the transform its envelope spectrum computes.
    speed_search: Option<&'a SpeedSearch>,
    speeds: Vec<(f64, Option<SpeedEstimate>)>,
}

impl<'a> WindowAnalyser<'a> {
    pub(super) fn new(
        model: &'a ModelFile,
        samples: &'a [f64],
        sample_rate: SampleRate,
        shaft: ShaftSpeed,
        window_s: f64,
        needed_order: f64,
    ) -> Self {
        let workspace = EnvelopeWorkspace::new();
        let (speed_search, speeds) = (None, Vec::new());
        Self { model, samples, sample_rate, shaft, window_s, needed_order, workspace, speed_search, speeds }
    }

    /// Also estimate each window's speed with `search` (see [`super::speed::WindowSpeeds`]).
    pub(super) fn estimating_speed(mut self, search: &'a SpeedSearch) -> Self {
        self.speed_search = Some(search);
        self
    }

    /// The windows' speed estimates, in the order they were analysed (empty unless [`Self::estimating_speed`]).
    pub(super) fn into_speeds(self) -> Vec<(f64, Option<SpeedEstimate>)> {
        self.speeds
    }

    /// Window `index`, the samples `range` of the record.
    pub(super) fn analyse(&mut self, index: usize, range: Range<usize>) -> Result<WindowAnalysis, DiagnosisError> {
        let start_s = range.start as f64 / self.sample_rate.hz();
        let window = &self.samples[range];
        let (rate, search) = (self.sample_rate, self.speed_search);
        let mut speed = None;
        let mut on_transform = |rfft: &[Complex64]| {
            speed = search.map(|search| search.estimate_from_rfft(rfft, window.len(), rate).ok());
        };
        let spectrum = self
            .workspace
            .envelope_spectrum_with_transform(
                window,
                rate,
                self.shaft,
                &self.model.metadata.demodulation,
                &mut on_transform,
            )
            .map_err(|source| DiagnosisError::Signal { source })?;
        if let Some(speed) = speed {
            self.speeds.push((start_s, speed));
        }
        let encoded =
            self.model.pipeline.encoder().encode(&spectrum).map_err(|e| self.feature_error(e, window, &spectrum))?;
        let members = self.model.member_probabilities(&spectrum, Some(&encoded.features)).map_err(|e| match e {
            crate::classifier::ClassifierError::Feature(f) => self.feature_error(f, window, &spectrum),
            source => DiagnosisError::Model { source },
        })?;
        Ok(WindowAnalysis {
            index,
            start_s,
            spectrum,
            encoded,
            probabilities: members.mean,
            member_probabilities: members.members,
        })
    }

    /// A window whose spectrum stops short of the encoder's orders is a record too short for the model.
    fn feature_error(&self, error: FeatureError, window: &[f64], spectrum: &EnvelopeSpectrum) -> DiagnosisError {
        let fs = self.sample_rate.hz();
        let too_short = |max_order, needed_order| DiagnosisError::TooShort {
            samples: window.len(),
            sample_rate_hz: fs,
            duration_s: window.len() as f64 / fs,
            max_order,
            needed_order,
            needed_s: self.window_s,
        };
        match error {
            FeatureError::PastNyquist { needed_order, max_order } => too_short(max_order, needed_order),
            FeatureError::SpanBelowResolution { .. } => too_short(spectrum.max_order(), self.needed_order),
            other => DiagnosisError::Features { source: other },
        }
    }
}
