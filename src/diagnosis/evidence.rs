//! The evidence behind an answer: how strongly each of the bearing's characteristic lines stands out of the record's
//! envelope spectrum (whatever the model reads), and, on request, the mean spectrum and features for plotting.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::bearing::CharacteristicOrders;
use crate::domain::ShaftSpeed;
use crate::dsp::{DemodulationBand, EnvelopeSpectrum};
use crate::features::{CharacteristicLine, EncodedFeatures, LineFeature, LineValidParams, Sideband};

/// Half-width of the window a characteristic line is looked for in, as a fraction of its order.
pub const EVIDENCE_TOLERANCE: f64 = 0.02;
/// Width of the background either side of a characteristic line's window, in orders.
pub const EVIDENCE_BACKGROUND_ORDERS: f64 = 1.0;
/// Most points of an evidence spectrum.
pub const MAX_EVIDENCE_POINTS: usize = 4096;

/// How strongly one of the bearing's characteristic lines stands out of the record's envelope spectrum, whatever the
/// model reads: the physical evidence an analyst checks. Each figure is the geometric mean over windows of
/// `peak / background`: the largest normalised amplitude within [`EVIDENCE_TOLERANCE`] of the line's order (slip
/// moves a line by a few %) over the median of [`EVIDENCE_BACKGROUND_ORDERS`] orders either side. About 1-3 is
/// the noise floor; a clear fault line stands 10-50 times above it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineEvidence {
    /// `bpfo`, `bpfi`, `two_bsf` (the ball fault's line), `ftf`, `shaft_1x` or `shaft_2x`.
    pub line: CharacteristicLine,
    /// The line's order (multiple of the shaft speed) and frequency at the record's speed.
    pub order: f64,
    pub hz: f64,
    /// Harmonics 1, 2, 3 of the line (fewer when the record's band stops short of them).
    pub peak_to_background: Vec<f64>,
    /// BPFI only: per harmonic, the larger of its two shaft sidebands (BPFI x h -+ 1x), which the inner race's
    /// passage through the load zone makes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shaft_sidebands_peak_to_background: Option<Vec<f64>>,
}

/// One feature of the evidence's line encoder with its figure: a harmonic of a line, or one of BPFI's shaft
/// sidebands on its own (where [`LineEvidence`] gives the larger of the two), the order it is read at and how far it
/// stands above its background (the same measure as [`LineEvidence`]): what a picture labels its markers with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LineFeatureEvidence {
    #[serde(flatten)]
    pub feature: LineFeature,
    pub order: f64,
    pub peak_to_background: f64,
}

/// The spectrum and features behind an answer, for plotting: the mean over the record's windows, or one window's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// The window this evidence is of; absent for the mean over every window.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub window: Option<usize>,
    /// Shaft orders of the points of `amplitude`.
    pub orders: Vec<f64>,
    /// The normalised envelope spectrum (the mean over windows, or the window's), up to the highest order the model
    /// reads, reduced to at most `MAX_EVIDENCE_POINTS` points by keeping the largest value of each run of bins
    /// (peaks survive).
    pub amplitude: Vec<f64>,
    pub centre_orders: Vec<f64>,
    /// The encoded features (the mean over windows, or the window's).
    pub features: Vec<f64>,
    /// Each line feature of the evidence (harmonics 1-3 of the bearing's lines, BPFI's sidebands one by one) over
    /// the same windows; empty when the record's band reaches none.
    pub line_features: Vec<LineFeatureEvidence>,
    /// The band each window was demodulated in, in window order; empty for the whole band.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub demodulation_bands: Vec<DemodulationBand>,
}

/// Add `values`' share of a mean over `count` windows to `mean` (sized to `values` on first use).
pub(super) fn add_to_mean(mean: &mut Vec<f64>, values: &[f64], count: usize) {
    if mean.is_empty() {
        mean.resize(values.len(), 0.0);
    }
    for (m, v) in mean.iter_mut().zip(values) {
        *m += v / count as f64;
    }
}

/// The mean over windows of the characteristic lines' log peak-to-background ratios.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LineEvidenceMean {
    orders: CharacteristicOrders,
    windows: usize,
    /// Chosen on the first window: every window has its length and rate, so what fits it fits them all.
    encoder: Option<LineValidParams>,
    chosen: bool,
    mean_ln: Vec<f64>,
}

impl LineEvidenceMean {
    /// For a record of `windows` windows of a bearing with these orders.
    pub(super) fn new(orders: CharacteristicOrders, windows: usize) -> Self {
        Self { orders, windows, encoder: None, chosen: false, mean_ln: Vec::new() }
    }

    pub(super) fn add(&mut self, spectrum: &EnvelopeSpectrum) {
        if !self.chosen {
            self.encoder = evidence_encoder(self.orders, spectrum);
            self.chosen = true;
        }
        if let Some(lines) = &self.encoder {
            if let Ok(found) = lines.encode_normalised(&spectrum.normalised, spectrum.order_step()) {
                add_to_mean(&mut self.mean_ln, &found.features, self.windows);
            }
        }
    }

    /// Every feature of the evidence encoder with its mean figure, in the encoder's layout order; none when the
    /// record's band reaches no line or a window could not be read.
    pub(super) fn feature_evidence(&self) -> Vec<LineFeatureEvidence> {
        match &self.encoder {
            Some(encoder) if self.mean_ln.len() == encoder.n_features() => {
                let orders = encoder.params().orders;
                let evidence = |(feature, ln): (LineFeature, &f64)| LineFeatureEvidence {
                    feature,
                    order: feature.order(&orders),
                    peak_to_background: ln.exp(),
                };
                encoder.layout().into_iter().zip(&self.mean_ln).map(evidence).collect()
            }
            _ => Vec::new(),
        }
    }

    /// The lines found, named through the evidence encoder's layout; none when the record's band reaches none of
    /// them or a window could not be read.
    pub(super) fn finish(self, shaft: ShaftSpeed) -> Vec<LineEvidence> {
        match &self.encoder {
            Some(encoder) if self.mean_ln.len() == encoder.n_features() => {
                let layout = encoder.layout();
                line_evidence(&encoder.params().orders, &layout, &self.mean_ln, shaft)
            }
            _ => Vec::new(),
        }
    }
}

/// The line encoder the evidence is read with: as many harmonics (3 at most) as the spectrum reaches.
fn evidence_encoder(orders: CharacteristicOrders, spectrum: &EnvelopeSpectrum) -> Option<LineValidParams> {
    LineValidParams::reaching(orders, spectrum, EVIDENCE_TOLERANCE, EVIDENCE_BACKGROUND_ORDERS, 3)
}

/// Named lines from the mean (over windows) of log features, each feature named by its entry of `layout`: a line's
/// harmonics in harmonic order, and per harmonic the larger of its shaft sidebands when the layout reads them. Lines
/// come in [`CharacteristicLine::ALL`] order, those the layout does not read left out.
fn line_evidence(
    orders: &CharacteristicOrders,
    layout: &[LineFeature],
    mean_ln: &[f64],
    shaft: ShaftSpeed,
) -> Vec<LineEvidence> {
    let ratio = |v: f64| v.exp();
    CharacteristicLine::ALL
        .into_iter()
        .filter_map(|line| {
            let mut carriers: BTreeMap<usize, f64> = BTreeMap::new();
            let mut sidebands: BTreeMap<usize, f64> = BTreeMap::new();
            for (feature, &value) in layout.iter().zip(mean_ln).filter(|(f, _)| f.line == line) {
                match feature.sideband {
                    Sideband::None => {
                        carriers.insert(feature.harmonic, value);
                    }
                    Sideband::Lower | Sideband::Upper => {
                        sidebands.entry(feature.harmonic).and_modify(|v| *v = v.max(value)).or_insert(value);
                    }
                }
            }
            if carriers.is_empty() {
                return None;
            }
            let order = line.order(orders);
            Some(LineEvidence {
                line,
                order,
                hz: order * shaft.hz(),
                peak_to_background: carriers.into_values().map(ratio).collect(),
                shaft_sidebands_peak_to_background: (!sidebands.is_empty())
                    .then(|| sidebands.into_values().map(ratio).collect()),
            })
        })
        .collect()
}

/// Which windows the evidence spectrum is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvidenceScope {
    /// The mean over every window of the record.
    Mean,
    /// One window, by its index.
    Window(usize),
}

/// The mean over windows (or one window's values) of the normalised spectrum and of the model's features, when the
/// caller asked for them.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SpectrumEvidenceMean {
    scope: EvidenceScope,
    windows: usize,
    spectrum: Vec<f64>,
    features: Vec<f64>,
    centre_orders: Vec<f64>,
    order_step: f64,
    bands: Vec<DemodulationBand>,
    /// A window's own line features; the mean's are the record's line evidence, computed once by the aggregate.
    window_lines: Option<LineEvidenceMean>,
}

impl SpectrumEvidenceMean {
    /// For the windows `scope` names, out of a record of `windows` windows of a bearing with these orders.
    pub(super) fn new(scope: EvidenceScope, windows: usize, orders: CharacteristicOrders) -> Self {
        let (windows, window_lines) = match scope {
            EvidenceScope::Mean => (windows, None),
            EvidenceScope::Window(_) => (1, Some(LineEvidenceMean::new(orders, 1))),
        };
        Self {
            scope,
            windows,
            spectrum: Vec::new(),
            features: Vec::new(),
            centre_orders: Vec::new(),
            order_step: 0.0,
            bands: Vec::new(),
            window_lines,
        }
    }

    /// Add window `index` if the scope takes it.
    pub(super) fn add(&mut self, index: usize, spectrum: &EnvelopeSpectrum, encoded: &EncodedFeatures) {
        if matches!(self.scope, EvidenceScope::Window(w) if w != index) {
            return;
        }
        if self.spectrum.is_empty() {
            self.centre_orders = encoded.centre_orders.clone();
            self.order_step = spectrum.order_step();
        }
        add_to_mean(&mut self.spectrum, &spectrum.normalised, self.windows);
        add_to_mean(&mut self.features, &encoded.features, self.windows);
        self.bands.extend(spectrum.band);
        if let Some(lines) = &mut self.window_lines {
            lines.add(spectrum);
        }
    }

    /// The evidence up to `needed_order`, the highest order the model reads; `record_lines` are the line features
    /// of the mean over every window.
    pub(super) fn finish(self, needed_order: f64, record_lines: Vec<LineFeatureEvidence>) -> Evidence {
        #[allow(clippy::cast_possible_truncation, reason = "a bin count, clamped to the spectrum's length")]
        let upto = ((needed_order / self.order_step).ceil() as usize + 1).min(self.spectrum.len());
        let (orders, amplitude) = reduce_peaks(&self.spectrum[..upto], self.order_step, MAX_EVIDENCE_POINTS);
        let (window, line_features) = match (self.scope, &self.window_lines) {
            (EvidenceScope::Window(w), Some(lines)) => (Some(w), lines.feature_evidence()),
            _ => (None, record_lines),
        };
        Evidence {
            window,
            orders,
            amplitude,
            centre_orders: self.centre_orders,
            features: self.features,
            line_features,
            demodulation_bands: self.bands,
        }
    }
}

/// Reduce a spectrum to at most `max_points` points, each the largest value of its run of bins, at the order of
/// that largest bin.
fn reduce_peaks(values: &[f64], order_step: f64, max_points: usize) -> (Vec<f64>, Vec<f64>) {
    if values.len() <= max_points {
        return ((0..values.len()).map(|i| i as f64 * order_step).collect(), values.to_vec());
    }
    let run = values.len().div_ceil(max_points);
    values
        .chunks(run)
        .enumerate()
        .map(|(c, chunk)| {
            let (offset, peak) =
                chunk.iter().enumerate().fold((0, f64::NEG_INFINITY), |b, (i, &v)| if v > b.1 { (i, v) } else { b });
            ((c * run + offset) as f64 * order_step, peak)
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::SampleRate;
    use crate::features::LineParams;
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};

    #[test]
    fn peak_reduction_keeps_every_peak_and_bounds_the_size() {
        let mut values = vec![0.0; 10_000];
        values[1234] = 1.0;
        values[9999] = 0.5;
        let (orders, amplitude) = reduce_peaks(&values, 0.01, 4096);
        assert!(amplitude.len() <= 4096);
        let i = amplitude.iter().position(|&v| v == 1.0).unwrap();
        assert!((orders[i] - 12.34).abs() < 1e-9);
        assert!(amplitude.contains(&0.5));
        let (o, a) = reduce_peaks(&values[..100], 0.01, 4096);
        assert_eq!((o.len(), a.len()), (100, 100));
    }

    fn cwru_orders() -> CharacteristicOrders {
        crate::bearing::BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders()
    }

    fn noise_spectrum(fs: f64, shaft: ShaftSpeed, seed: u64) -> EnvelopeSpectrum {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise: Vec<f64> = (0..(2.0 * fs) as usize).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rate = SampleRate::new(fs).unwrap();
        crate::dsp::envelope_spectrum(&noise, rate, shaft, &crate::dsp::BandSelection::WholeBand).unwrap()
    }

    /// The evidence reads as many harmonics (3 at most) as the record's band reaches, none when it reaches no line,
    /// and names each line with its order and frequency.
    #[test]
    fn line_evidence_reads_the_harmonics_the_band_reaches() {
        let orders = cwru_orders();
        let shaft = ShaftSpeed::from_hz(30.0).unwrap();
        for (seed, (fs, harmonics)) in
            [(300.0, None), (600.0, Some(1)), (900.0, Some(2)), (2000.0, Some(3)), (12_000.0, Some(3))]
                .into_iter()
                .enumerate()
        {
            let spectrum = noise_spectrum(fs, shaft, seed as u64);
            let encoder = evidence_encoder(orders, &spectrum);
            assert_eq!(encoder.map(|e| e.params().harmonics), harmonics, "{fs} Hz");
            let Some(encoder) = encoder else { continue };
            let ln = encoder.encode_normalised(&spectrum.normalised, spectrum.order_step()).unwrap().features;
            let lines = line_evidence(&orders, &encoder.layout(), &ln, shaft);
            let names: Vec<&str> = lines.iter().map(|l| l.line.as_str()).collect();
            assert_eq!(names, ["bpfo", "bpfi", "two_bsf", "ftf", "shaft_1x", "shaft_2x"]);
            let bpfi = &lines[1];
            assert_eq!(bpfi.peak_to_background.len(), harmonics.unwrap());
            assert_eq!(bpfi.shaft_sidebands_peak_to_background.as_ref().unwrap().len(), harmonics.unwrap());
            assert!((bpfi.hz - orders.bpfi * 30.0).abs() < 1e-9 && lines[4].order == 1.0);
            // Noise: every line near its background (a ratio of a peak to a median is above 1, but not by much).
            assert!(lines.iter().flat_map(|l| &l.peak_to_background).all(|&r| r > 0.5 && r < 8.0), "{lines:?}");
        }
    }

    /// The evidence finds each value by its feature's name: a shuffled layout with its values shuffled alike gives
    /// the same evidence, and a value renamed to another line moves to that line.
    #[test]
    fn line_evidence_follows_the_layout_not_the_positions() {
        let orders = cwru_orders();
        let shaft = ShaftSpeed::from_hz(30.0).unwrap();
        let encoder = LineParams::new(orders, 3, EVIDENCE_TOLERANCE, EVIDENCE_BACKGROUND_ORDERS).check().unwrap();
        let layout = encoder.layout();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let values: Vec<f64> = (0..layout.len()).map(|_| rng.random_range(-1.0..3.0)).collect();
        let expected = line_evidence(&orders, &layout, &values, shaft);
        let bpfi = &expected[1];
        assert_eq!(bpfi.peak_to_background, [values[3].exp(), values[6].exp(), values[9].exp()]);
        let sidebands =
            [values[4].max(values[5]).exp(), values[7].max(values[8]).exp(), values[10].max(values[11]).exp()];
        assert_eq!(bpfi.shaft_sidebands_peak_to_background.as_deref(), Some(&sidebands[..]));
        for _ in 0..20 {
            let mut pairs: Vec<(LineFeature, f64)> = layout.iter().copied().zip(values.iter().copied()).collect();
            pairs.shuffle(&mut rng);
            let (shuffled, shuffled_values): (Vec<LineFeature>, Vec<f64>) = pairs.into_iter().unzip();
            assert_eq!(line_evidence(&orders, &shuffled, &shuffled_values, shaft), expected);
        }
        // Relabel BPFO x 1 as 2 x BSF x 4 (a harmonic the layout did not have): BPFO loses it, 2 x BSF gains it.
        let mut renamed = layout.clone();
        renamed[0] = LineFeature::carrier(CharacteristicLine::TwoBsf, 4);
        let moved = line_evidence(&orders, &renamed, &values, shaft);
        assert_eq!(moved[0].peak_to_background, expected[0].peak_to_background[1..]);
        assert_eq!(moved[2].peak_to_background.last(), Some(&values[0].exp()));
        // Without the shaft lines in the layout, their evidence is left out.
        let without = LineParams::new(orders, 3, EVIDENCE_TOLERANCE, 1.0).shaft_lines(false).check().unwrap();
        let names: Vec<CharacteristicLine> =
            line_evidence(&orders, &without.layout(), &values, shaft).iter().map(|l| l.line).collect();
        assert_eq!(names, [CharacteristicLine::Bpfo, CharacteristicLine::Bpfi, CharacteristicLine::TwoBsf]);
    }
}
