//! The order-band encoder of thesis eq. 60-64: the normalised envelope spectrum reduced to N features, each the
//! largest amplitude in one band of shaft orders.
//!
//! With `order_step` the spacing of the spectrum's bins in orders:
//! - `di = round(span / order_step)` bins per band (eq. 63);
//! - band n (0-based) covers bins `[i_n, i_n + di)` with `i_n = n * round(di (1 - overlap))` (eq. 62, `i_0 = 0`);
//! - `S[n] = max normalised[i_n .. i_n + di]` (eq. 60) and its centre order `(order(i_n) + order(i_n + di)) / 2` (eq. 61).
//!
//! Rounding is half-to-even, as numpy and Python's `round` do, so the features match the reference implementation bit
//! for bit. Bands are defined in orders: a 1 s and a 4 s record of one machine have different bin counts per band but
//! cover the same orders, so their features are comparable.
//!
//! Also the line encoder ([`LineParams`]): the spectrum read at the bearing's own characteristic lines, each feature
//! named by a [`LineFeature`] of [`LineValidParams::layout`] (line, harmonic, sideband), so whoever reads the
//! features (a diagnosis' evidence) finds them by name, not by position.
//!
//! Settings follow one rule: `XParams` (unchecked, what files and users write) -> `check()` -> `XValidParams`
//! (checked, the only way to encode) -> `encode` -> [`EncodedFeatures`]: [`BandParams`] -> [`BandValidParams`],
//! [`LineParams`] -> [`LineValidParams`], and for either kind [`EncoderParams`] -> [`EncoderValidParams`].

use serde::{Deserialize, Serialize};

use crate::bearing::CharacteristicOrders;
use crate::dsp::EnvelopeSpectrum;

/// Errors from setting up or applying the encoder.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FeatureError {
    #[error("encoder parameter '{field}' must be {expected}, got {value}")]
    InvalidParam { field: &'static str, expected: &'static str, value: f64 },
    #[error(
        "band span of {span_orders} orders is narrower than one spectrum bin ({order_step} orders); \
         use a longer record or a wider span"
    )]
    SpanBelowResolution { span_orders: f64, order_step: f64 },
    #[error(
        "the encoder needs orders up to {needed_order:.3} but the record only reaches order {max_order:.3} \
         (Nyquist); lower the span or the number of features, or sample faster"
    )]
    PastNyquist { needed_order: f64, max_order: f64 },
    #[error("the spectrum has an order step of {order_step}, expected a finite positive number")]
    BadOrderStep { order_step: f64 },
}

/// Unchecked settings of the band encoder (linfa style: build, then `check` into [`BandValidParams`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandParams {
    /// Width of one band in shaft orders (the thesis' Δf_nh).
    pub span_orders: f64,
    /// Number of bands N.
    pub n_features: usize,
    /// Overlap σ of neighbouring bands as a fraction of the span: below 0.5; negative values leave gaps.
    pub overlap: f64,
}

impl Default for BandParams {
    /// The thesis' best Paderborn encoder was span 0.48, overlap -1.0; 44 bands then reach about order 42.
    fn default() -> Self {
        Self { span_orders: 0.48, n_features: 44, overlap: -1.0 }
    }
}

impl BandParams {
    pub fn new(span_orders: f64, n_features: usize, overlap: f64) -> Self {
        Self { span_orders, n_features, overlap }
    }

    pub fn span_orders(mut self, span_orders: f64) -> Self {
        self.span_orders = span_orders;
        self
    }

    pub fn n_features(mut self, n_features: usize) -> Self {
        self.n_features = n_features;
        self
    }

    pub fn overlap(mut self, overlap: f64) -> Self {
        self.overlap = overlap;
        self
    }

    /// Largest N accepted: more bands than that is a mistake, not a feature set.
    pub const MAX_FEATURES: usize = 10_000;
    /// Gaps wider than ten spans leave nearly all of the spectrum unread.
    pub const MIN_OVERLAP: f64 = -10.0;

    pub fn check(self) -> Result<BandValidParams, FeatureError> {
        if !(self.span_orders.is_finite() && self.span_orders > 0.0 && self.span_orders <= 1000.0) {
            return Err(FeatureError::InvalidParam {
                field: "span_orders",
                expected: "a finite number of orders in (0, 1000]",
                value: self.span_orders,
            });
        }
        if !(1..=Self::MAX_FEATURES).contains(&self.n_features) {
            return Err(FeatureError::InvalidParam {
                field: "n_features",
                expected: "between 1 and 10000",
                value: self.n_features as f64,
            });
        }
        if !(self.overlap.is_finite() && self.overlap < 0.5 && self.overlap >= Self::MIN_OVERLAP) {
            return Err(FeatureError::InvalidParam {
                field: "overlap",
                expected: "in [-10, 0.5): below 0.5 so a band never overlaps two others",
                value: self.overlap,
            });
        }
        Ok(BandValidParams { params: self })
    }
}

/// Checked band-encoder settings, ready to encode spectra.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "BandParams", into = "BandParams")]
pub struct BandValidParams {
    params: BandParams,
}

impl TryFrom<BandParams> for BandValidParams {
    type Error = FeatureError;
    fn try_from(p: BandParams) -> Result<Self, Self::Error> {
        p.check()
    }
}

impl From<BandValidParams> for BandParams {
    fn from(e: BandValidParams) -> Self {
        e.params
    }
}

/// Where the bands fall on one spectrum's bins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BandPlacement {
    /// Bins per band, `di`.
    pub bins_per_band: usize,
    /// Distance in bins from one band's start to the next, `round(di (1 - overlap))`.
    pub stride_bins: usize,
    pub n_features: usize,
}

impl BandPlacement {
    /// One past the last bin read: the spectrum must have at least this many bins.
    pub fn bins_needed(&self) -> usize {
        (self.n_features - 1) * self.stride_bins + self.bins_per_band
    }
}

/// The encoded features and the centre order of each band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EncodedFeatures {
    pub centre_orders: Vec<f64>,
    pub features: Vec<f64>,
}

impl BandValidParams {
    pub fn params(&self) -> BandParams {
        self.params
    }

    pub fn n_features(&self) -> usize {
        self.params.n_features
    }

    /// Band positions on a spectrum whose bins are `order_step` orders apart.
    pub fn placement(&self, order_step: f64) -> Result<BandPlacement, FeatureError> {
        if !(order_step.is_finite() && order_step > 0.0) {
            return Err(FeatureError::BadOrderStep { order_step });
        }
        let bins = (self.params.span_orders / order_step).round_ties_even();
        if bins < 1.0 {
            return Err(FeatureError::SpanBelowResolution { span_orders: self.params.span_orders, order_step });
        }
        if bins > 1e9 {
            return Err(FeatureError::BadOrderStep { order_step });
        }
        // overlap < 0.5 makes di (1 - overlap) > di / 2 >= 0.5, which rounds to at least 1.
        #[allow(
            clippy::cast_possible_truncation,
            reason = "whole numbers: `bins` is in [1, 1e9], and the stride at most 11 times that (overlap >= -10)"
        )]
        let (bins_per_band, stride_bins) = {
            let bins_per_band = bins as usize;
            (bins_per_band, ((bins_per_band as f64) * (1.0 - self.params.overlap)).round_ties_even().max(1.0) as usize)
        };
        Ok(BandPlacement { bins_per_band, stride_bins, n_features: self.params.n_features })
    }

    /// The highest order this encoder reads on a spectrum with this bin spacing.
    pub fn highest_order(&self, order_step: f64) -> Result<f64, FeatureError> {
        let placement = self.placement(order_step)?;
        Ok(placement.bins_needed().saturating_sub(1) as f64 * order_step)
    }

    /// Encode a normalised spectrum given as amplitudes with their bin spacing in orders.
    pub fn encode_normalised(&self, normalised: &[f64], order_step: f64) -> Result<EncodedFeatures, FeatureError> {
        let placement = self.placement(order_step)?;
        let needed = placement.bins_needed();
        if needed > normalised.len() {
            return Err(FeatureError::PastNyquist {
                needed_order: (needed - 1) as f64 * order_step,
                max_order: normalised.len().saturating_sub(1) as f64 * order_step,
            });
        }
        let mut centre_orders = Vec::with_capacity(placement.n_features);
        let mut features = Vec::with_capacity(placement.n_features);
        for n in 0..placement.n_features {
            let start = n * placement.stride_bins;
            let end = start + placement.bins_per_band;
            let peak = normalised[start..end].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            features.push(peak);
            centre_orders.push((start as f64 * order_step + end as f64 * order_step) / 2.0);
        }
        Ok(EncodedFeatures { centre_orders, features })
    }

    /// Encode an envelope spectrum's normalised amplitude.
    pub fn encode(&self, spectrum: &EnvelopeSpectrum) -> Result<EncodedFeatures, FeatureError> {
        self.encode_normalised(&spectrum.normalised, spectrum.order_step())
    }
}

/// Settings of the line encoder: the spectrum read at the bearing's own characteristic lines.
///
/// Features, in this order (k = `harmonics`; named by [`LineValidParams::layout`]): BPFO x 1..k; for each h in
/// 1..k, BPFI x h and its shaft sidebands BPFI x h - 1 and BPFI x h + 1; 2 x BSF x 1..k; then, unless `shaft_lines`
/// is false, FTF, 1x and 2x. Each feature is `ln((peak + eps) / (background + eps))`: `peak` the largest normalised
/// amplitude within `tolerance x (the fault line's order)` of the expected order (slip moves a fault line by a few %
/// of itself, and a sideband with its carrier), at least the nearest bin; `background` the median of the
/// `background_orders` on each side of that window. A ratio to the local background means the same on any geometry, window length and
/// fault size, where a band maximum depends on the spectrum's own normalisation; the logarithm keeps a 100x line
/// from dwarfing the 3x lines a small fault makes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineParams {
    /// The bearing's characteristic orders.
    pub orders: CharacteristicOrders,
    /// Harmonics 1..=harmonics of BPFO, BPFI (with sidebands) and 2 x BSF.
    pub harmonics: usize,
    /// Half-width of the window around each line, as a fraction of the fault line's order.
    pub tolerance: f64,
    /// Width in orders of the background neighbourhood on each side of a line's window.
    pub background_orders: f64,
    /// Whether to read FTF, 1x and 2x. Their level comes from the machine (unbalance, misalignment, looseness,
    /// the load zone's modulation) as much as from a fault, so a model trained on simulated faults learns from
    /// them a rig's shaft lines, not a fault's; such models leave them out. Files written before this field
    /// existed read them.
    #[serde(default = "default_shaft_lines")]
    pub shaft_lines: bool,
}

/// What settings written before `shaft_lines` existed meant: the shaft lines were always read.
pub(crate) fn default_shaft_lines() -> bool {
    true
}

/// Added to peak and background so that an all-zero neighbourhood gives a finite feature.
const LINE_EPS: f64 = 1e-6;

impl LineParams {
    pub const MAX_HARMONICS: usize = 20;
    /// The widest tolerance, a fraction of a line's order.
    pub const MAX_TOLERANCE: f64 = 0.2;
    /// The widest background, orders on each side of a line.
    pub const MAX_BACKGROUND_ORDERS: f64 = 10.0;

    pub fn new(orders: CharacteristicOrders, harmonics: usize, tolerance: f64, background_orders: f64) -> Self {
        Self { orders, harmonics, tolerance, background_orders, shaft_lines: true }
    }

    /// Read (true, the default) or leave out (false) the FTF, 1x and 2x lines.
    pub fn shaft_lines(mut self, shaft_lines: bool) -> Self {
        self.shaft_lines = shaft_lines;
        self
    }

    pub fn check(self) -> Result<LineValidParams, FeatureError> {
        let o = self.orders;
        for (field, value) in
            [("orders.ftf", o.ftf), ("orders.bpfo", o.bpfo), ("orders.bpfi", o.bpfi), ("orders.two_bsf", o.two_bsf)]
        {
            if !(value.is_finite() && value > 0.0 && value <= 1000.0) {
                return Err(FeatureError::InvalidParam { field, expected: "a finite order in (0, 1000]", value });
            }
        }
        if !(1..=Self::MAX_HARMONICS).contains(&self.harmonics) {
            return Err(FeatureError::InvalidParam {
                field: "harmonics",
                expected: "between 1 and 20",
                value: self.harmonics as f64,
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance <= Self::MAX_TOLERANCE) {
            return Err(FeatureError::InvalidParam {
                field: "tolerance",
                expected: "a fraction in (0, 0.2]",
                value: self.tolerance,
            });
        }
        let background = self.background_orders;
        if !(background.is_finite() && background > 0.0 && background <= Self::MAX_BACKGROUND_ORDERS) {
            return Err(FeatureError::InvalidParam {
                field: "background_orders",
                expected: "a width in (0, 10] orders",
                value: self.background_orders,
            });
        }
        Ok(LineValidParams { params: self })
    }
}

/// Checked line-encoder settings, ready to encode spectra.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LineParams", into = "LineParams")]
pub struct LineValidParams {
    params: LineParams,
}

impl TryFrom<LineParams> for LineValidParams {
    type Error = FeatureError;
    fn try_from(p: LineParams) -> Result<Self, Self::Error> {
        p.check()
    }
}

impl From<LineValidParams> for LineParams {
    fn from(e: LineValidParams) -> Self {
        e.params
    }
}

/// A characteristic line of the bearing or of its shaft: what a line feature and a diagnosis' evidence are named by.
/// Serialised as `bpfo`, `bpfi`, `two_bsf` (the ball fault's line), `ftf`, `shaft_1x` and `shaft_2x`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum CharacteristicLine {
    #[serde(rename = "bpfo")]
    Bpfo,
    #[serde(rename = "bpfi")]
    Bpfi,
    #[serde(rename = "two_bsf")]
    TwoBsf,
    #[serde(rename = "ftf")]
    Ftf,
    #[serde(rename = "shaft_1x")]
    Shaft1x,
    #[serde(rename = "shaft_2x")]
    Shaft2x,
}

impl CharacteristicLine {
    /// Every line, in the order a diagnosis lists its evidence.
    pub const ALL: [CharacteristicLine; 6] = [
        CharacteristicLine::Bpfo,
        CharacteristicLine::Bpfi,
        CharacteristicLine::TwoBsf,
        CharacteristicLine::Ftf,
        CharacteristicLine::Shaft1x,
        CharacteristicLine::Shaft2x,
    ];

    /// The name the line is serialised as.
    pub fn as_str(self) -> &'static str {
        match self {
            CharacteristicLine::Bpfo => "bpfo",
            CharacteristicLine::Bpfi => "bpfi",
            CharacteristicLine::TwoBsf => "two_bsf",
            CharacteristicLine::Ftf => "ftf",
            CharacteristicLine::Shaft1x => "shaft_1x",
            CharacteristicLine::Shaft2x => "shaft_2x",
        }
    }

    /// The line's order (its first harmonic, in multiples of the shaft speed) for a bearing's orders.
    pub fn order(self, orders: &CharacteristicOrders) -> f64 {
        match self {
            CharacteristicLine::Bpfo => orders.bpfo,
            CharacteristicLine::Bpfi => orders.bpfi,
            CharacteristicLine::TwoBsf => orders.two_bsf,
            CharacteristicLine::Ftf => orders.ftf,
            CharacteristicLine::Shaft1x => 1.0,
            CharacteristicLine::Shaft2x => 2.0,
        }
    }
}

impl std::fmt::Display for CharacteristicLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Where a line feature sits relative to a harmonic of its line: on it, or one shaft order below or above it (the
/// sidebands an inner race fault's passage through the load zone makes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sideband {
    None,
    Lower,
    Upper,
}

/// What one feature of the line encoder reads: harmonic `harmonic` (1 = the line itself) of `line`, or one of its
/// shaft sidebands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LineFeature {
    pub line: CharacteristicLine,
    pub harmonic: usize,
    pub sideband: Sideband,
}

impl LineFeature {
    /// Harmonic `harmonic` of `line` itself.
    pub fn carrier(line: CharacteristicLine, harmonic: usize) -> Self {
        Self { line, harmonic, sideband: Sideband::None }
    }

    /// The order of the harmonic the feature belongs to; a sideband's window is as wide as its carrier's.
    pub fn carrier_order(&self, orders: &CharacteristicOrders) -> f64 {
        self.harmonic as f64 * self.line.order(orders)
    }

    /// The order the feature reads.
    pub fn order(&self, orders: &CharacteristicOrders) -> f64 {
        let carrier = self.carrier_order(orders);
        match self.sideband {
            Sideband::None => carrier,
            Sideband::Lower => carrier - 1.0,
            Sideband::Upper => carrier + 1.0,
        }
    }
}

/// One line read by the line encoder: expected order and half-width of its window, both in orders.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Line {
    order: f64,
    half_width: f64,
}

/// Bins of one line on a given grid: the peak window `[lo, hi]` and the background bins beside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LineBins {
    lo: usize,
    hi: usize,
    background: usize,
}

impl LineValidParams {
    pub fn params(&self) -> LineParams {
        self.params
    }

    /// The encoder with as many harmonics (up to `max_harmonics`) as `spectrum` reaches, shaft lines included;
    /// `None` when it reaches not even the first harmonics. Diagnosis reads its line evidence and the pictures their
    /// markers with it, so both name the same lines at the same orders.
    pub fn reaching(
        orders: CharacteristicOrders,
        spectrum: &EnvelopeSpectrum,
        tolerance: f64,
        background_orders: f64,
        max_harmonics: usize,
    ) -> Option<Self> {
        (1..=max_harmonics).rev().find_map(|harmonics| {
            let encoder = LineParams::new(orders, harmonics, tolerance, background_orders).check().ok()?;
            let reach = encoder.highest_order(spectrum.order_step()).ok()?;
            (reach < spectrum.max_order()).then_some(encoder)
        })
    }

    pub fn n_features(&self) -> usize {
        5 * self.params.harmonics + if self.params.shaft_lines { 3 } else { 0 }
    }

    /// What each feature reads, in the order of [`LineValidParams::encode_normalised`]'s output (see
    /// [`LineParams`]): the one contract between the features and whoever names them.
    pub fn layout(&self) -> Vec<LineFeature> {
        use CharacteristicLine::{Bpfi, Bpfo, Ftf, Shaft1x, Shaft2x, TwoBsf};
        let harmonics = 1..=self.params.harmonics;
        let mut layout = Vec::with_capacity(self.n_features());
        layout.extend(harmonics.clone().map(|h| LineFeature::carrier(Bpfo, h)));
        for harmonic in harmonics.clone() {
            for sideband in [Sideband::None, Sideband::Lower, Sideband::Upper] {
                layout.push(LineFeature { line: Bpfi, harmonic, sideband });
            }
        }
        layout.extend(harmonics.map(|h| LineFeature::carrier(TwoBsf, h)));
        if self.params.shaft_lines {
            layout.extend([Ftf, Shaft1x, Shaft2x].map(|line| LineFeature::carrier(line, 1)));
        }
        layout
    }

    /// The window of each feature of [`LineValidParams::layout`].
    fn lines(&self) -> Vec<Line> {
        let orders = &self.params.orders;
        let line = |feature: &LineFeature| Line {
            order: feature.order(orders),
            half_width: self.params.tolerance * feature.carrier_order(orders),
        };
        self.layout().iter().map(line).collect()
    }

    /// The bins of one line; bin 0 (the envelope's mean) is never read.
    fn bins(&self, line: &Line, order_step: f64) -> LineBins {
        let nearest = (line.order / order_step).round().max(1.0);
        let lo = ((line.order - line.half_width) / order_step).floor().max(1.0).min(nearest);
        let hi = ((line.order + line.half_width) / order_step).ceil().max(nearest);
        let background = (self.params.background_orders / order_step).round().max(1.0);
        #[allow(
            clippy::cast_possible_truncation,
            reason = "whole numbers below 1e13: orders are at most 1e3 x 20 harmonics, steps above 1e-9 (check_step)"
        )]
        LineBins { lo: lo as usize, hi: hi as usize, background: background as usize }
    }

    fn check_step(order_step: f64) -> Result<(), FeatureError> {
        // Below 1e-9 orders per bin the bin indices of a line overflow; no real record is that long.
        if !(order_step.is_finite() && order_step > 1e-9) {
            return Err(FeatureError::BadOrderStep { order_step });
        }
        Ok(())
    }

    /// The highest order this encoder reads on a spectrum with this bin spacing.
    pub fn highest_order(&self, order_step: f64) -> Result<f64, FeatureError> {
        Self::check_step(order_step)?;
        let last = self.lines().iter().map(|l| self.bins(l, order_step)).map(|b| b.hi + b.background).max();
        Ok(last.unwrap_or(0) as f64 * order_step)
    }

    /// Encode a normalised spectrum given as amplitudes with their bin spacing in orders.
    pub fn encode_normalised(&self, normalised: &[f64], order_step: f64) -> Result<EncodedFeatures, FeatureError> {
        Self::check_step(order_step)?;
        let lines = self.lines();
        let mut centre_orders = Vec::with_capacity(lines.len());
        let mut features = Vec::with_capacity(lines.len());
        let mut background = Vec::new();
        for line in &lines {
            let b = self.bins(line, order_step);
            let end = b.hi + b.background;
            if end >= normalised.len() {
                return Err(FeatureError::PastNyquist {
                    needed_order: end as f64 * order_step,
                    max_order: normalised.len().saturating_sub(1) as f64 * order_step,
                });
            }
            let peak = normalised[b.lo..=b.hi].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            background.clear();
            background.extend_from_slice(&normalised[b.lo.saturating_sub(b.background).max(1)..b.lo]);
            background.extend_from_slice(&normalised[b.hi + 1..=end]);
            features.push(((peak + LINE_EPS) / (median(&mut background) + LINE_EPS)).ln());
            centre_orders.push(line.order);
        }
        Ok(EncodedFeatures { centre_orders, features })
    }
}

/// Median of a non-empty slice (mean of the two middle values for an even count); reorders the slice.
fn median(values: &mut [f64]) -> f64 {
    values.sort_unstable_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// Slip of a rolling bearing, as a fraction of a line's order: its lines wander by up to this much (1-2 %, the span
/// of the simulator's cage slip), so two lines closer than their combined slip cannot be told apart.
pub const BEARING_SLIP: f64 = 0.02;

/// A race line that a harmonic of the ball fault's line (2 x BSF) cannot be told from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BallLineConflict {
    /// Harmonic of 2 x BSF, 1 = the line itself.
    pub ball_harmonic: usize,
    pub ball_order: f64,
    /// The race line: a harmonic of BPFO or BPFI, on it or one shaft order below or above it (the shaft-order
    /// modulation an inner race spall and an outer race spall outside the load zone make).
    pub race: LineFeature,
    pub race_order: f64,
    /// How far apart the two lines are, in orders.
    pub separation_orders: f64,
    /// How far apart they must be to be told apart: `slip (ball order + race carrier order) + 2 bins`.
    pub needed_orders: f64,
}

impl BallLineConflict {
    /// The conflict in a plant engineer's words, for `window_s` windows at `lowest_rpm` (what set the bins): which
    /// race line 2 x BSF sits next to and what a model with a ball class will make of it.
    pub fn describe(&self, window_s: f64, lowest_rpm: f64) -> String {
        let sideband = match self.race.sideband {
            Sideband::None => "",
            Sideband::Lower => " -1x",
            Sideband::Upper => " +1x",
        };
        format!(
            "2 x BSF ({:.3} orders) lies {:.3} orders from {} x{}{sideband} ({:.3} orders), closer than the {:.3} \
             orders that {:.0} % slip of each line and the bins of {window_s} s windows at {lowest_rpm:.0} rpm need to \
             tell them apart: the model reads that race line's energy as ball evidence, so race faults (an outer race \
             spall outside the load zone shows mostly as BPFO +- 1x) may be called ball (docs/results.md, \"Ball \
             faults as a class\")",
            self.ball_order,
            self.separation_orders,
            self.race.line.as_str(),
            self.race.harmonic,
            self.race_order,
            self.needed_orders,
            100.0 * BEARING_SLIP,
        )
    }
}

/// The race lines that harmonics 1..=`harmonics` of 2 x BSF cannot be told from on a spectrum of bins
/// `order_step` orders apart, nearest first within each ball harmonic.
///
/// Two lines conflict when they are closer than `slip x (ball order + race carrier order) + 2 x order_step`: each
/// wanders by `slip` of its own carrier (a sideband with its carrier, as the line encoder's windows do), and a line
/// reaches one bin beyond its own (the envelope spectrum is not tapered) into a window the encoder rounds outwards by
/// up to one bin. The race lines are every harmonic of BPFO and BPFI with its -1x and +1x sidebands. A model whose
/// ball line conflicts reads a race fault's energy as ball evidence: on deep-groove bearings 2 x BSF sits within a
/// few % of BPFO + 1x, the strongest line of an outer race spall outside the load zone.
pub fn ball_line_conflicts(
    orders: &CharacteristicOrders,
    harmonics: usize,
    slip: f64,
    order_step: f64,
) -> Vec<BallLineConflict> {
    use CharacteristicLine::{Bpfi, Bpfo, TwoBsf};
    let mut out = Vec::new();
    for ball_harmonic in 1..=harmonics {
        let ball_order = LineFeature::carrier(TwoBsf, ball_harmonic).order(orders);
        let mut found = Vec::new();
        for line in [Bpfo, Bpfi] {
            // Harmonics of the race line up to one past the ball line's reach (a lower sideband can reach down).
            let reach = ball_order * (1.0 + 2.0 * slip) + 1.0 + 2.0 * order_step;
            let last = (reach / line.order(orders)).ceil().max(1.0);
            #[allow(clippy::cast_possible_truncation, reason = "a whole number of harmonics, orders checked finite")]
            let last = last.min(1e6) as usize;
            for harmonic in 1..=last {
                for sideband in [Sideband::None, Sideband::Lower, Sideband::Upper] {
                    let race = LineFeature { line, harmonic, sideband };
                    let race_order = race.order(orders);
                    let separation_orders = (ball_order - race_order).abs();
                    let needed_orders = slip * (ball_order + race.carrier_order(orders)) + 2.0 * order_step;
                    if separation_orders < needed_orders {
                        found.push(BallLineConflict {
                            ball_harmonic,
                            ball_order,
                            race,
                            race_order,
                            separation_orders,
                            needed_orders,
                        });
                    }
                }
            }
        }
        found.sort_by(|a, b| a.separation_orders.total_cmp(&b.separation_orders));
        out.extend(found);
    }
    out
}

/// Which encoder a model uses: the thesis' bands or the bearing's lines. Its names (`bands`, `lines`) are the same
/// in serde and on the command line (`clap::ValueEnum`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum EncoderKind {
    #[default]
    Bands,
    Lines,
}

/// Unchecked settings of either encoder. In JSON the fields alone say which (bands: `span_orders`, `n_features`,
/// `overlap`; lines: `orders`, `harmonics`, ...), so metadata written before the line encoder existed still reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum EncoderParams {
    Bands(BandParams),
    Lines(LineParams),
}

impl From<BandParams> for EncoderParams {
    fn from(p: BandParams) -> Self {
        EncoderParams::Bands(p)
    }
}

impl From<LineParams> for EncoderParams {
    fn from(p: LineParams) -> Self {
        EncoderParams::Lines(p)
    }
}

impl EncoderParams {
    pub fn check(self) -> Result<EncoderValidParams, FeatureError> {
        Ok(match self {
            EncoderParams::Bands(p) => EncoderValidParams::Bands(p.check()?),
            EncoderParams::Lines(p) => EncoderValidParams::Lines(p.check()?),
        })
    }

    pub fn kind(&self) -> EncoderKind {
        match self {
            EncoderParams::Bands(_) => EncoderKind::Bands,
            EncoderParams::Lines(_) => EncoderKind::Lines,
        }
    }
}

/// Checked settings of either encoder, ready to encode spectra.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EncoderValidParams {
    Bands(BandValidParams),
    Lines(LineValidParams),
}

impl From<BandValidParams> for EncoderValidParams {
    fn from(e: BandValidParams) -> Self {
        EncoderValidParams::Bands(e)
    }
}

impl From<LineValidParams> for EncoderValidParams {
    fn from(e: LineValidParams) -> Self {
        EncoderValidParams::Lines(e)
    }
}

impl EncoderValidParams {
    pub fn params(&self) -> EncoderParams {
        match self {
            EncoderValidParams::Bands(e) => EncoderParams::Bands(e.params()),
            EncoderValidParams::Lines(e) => EncoderParams::Lines(e.params()),
        }
    }

    pub fn kind(&self) -> EncoderKind {
        self.params().kind()
    }

    pub fn n_features(&self) -> usize {
        match self {
            EncoderValidParams::Bands(e) => e.n_features(),
            EncoderValidParams::Lines(e) => e.n_features(),
        }
    }

    pub fn highest_order(&self, order_step: f64) -> Result<f64, FeatureError> {
        match self {
            EncoderValidParams::Bands(e) => e.highest_order(order_step),
            EncoderValidParams::Lines(e) => e.highest_order(order_step),
        }
    }

    pub fn encode_normalised(&self, normalised: &[f64], order_step: f64) -> Result<EncodedFeatures, FeatureError> {
        match self {
            EncoderValidParams::Bands(e) => e.encode_normalised(normalised, order_step),
            EncoderValidParams::Lines(e) => e.encode_normalised(normalised, order_step),
        }
    }

    pub fn encode(&self, spectrum: &EnvelopeSpectrum) -> Result<EncodedFeatures, FeatureError> {
        self.encode_normalised(&spectrum.normalised, spectrum.order_step())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoder(span: f64, n: usize, overlap: f64) -> BandValidParams {
        BandParams::new(span, n, overlap).check().unwrap()
    }

    /// The obvious definition: for each band, scan every bin and keep those whose index falls inside it.
    fn reference_encode(x: &[f64], order_step: f64, span: f64, n: usize, overlap: f64) -> Vec<f64> {
        let di = (span / order_step).round_ties_even() as i64;
        let stride = ((di as f64) * (1.0 - overlap)).round_ties_even() as i64;
        (0..n as i64)
            .map(|band| {
                let lo = band * stride;
                x.iter()
                    .enumerate()
                    .filter(|(i, _)| (*i as i64) >= lo && (*i as i64) < lo + di)
                    .map(|(_, v)| *v)
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect()
    }

    #[test]
    fn matches_reference_over_many_layouts() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..300 {
            let len = rng.random_range(50..3000);
            let x: Vec<f64> = (0..len).map(|_| rng.random::<f64>()).collect();
            let order_step = rng.random_range(0.002..0.05);
            let span = rng.random_range(0.05..1.0);
            let overlap = rng.random_range(-1.5..0.49);
            let n = rng.random_range(1..60);
            let enc = encoder(span, n, overlap);
            match enc.encode_normalised(&x, order_step) {
                Ok(got) => {
                    let want = reference_encode(&x, order_step, span, n, overlap);
                    if let Some(i) = (0..n).find(|&i| got.features[i] != want[i]) {
                        panic!("case {case}: len {len} first differing band {i}: {} vs {}", got.features[i], want[i]);
                    }
                }
                Err(FeatureError::PastNyquist { needed_order, max_order }) => {
                    assert!(needed_order > max_order, "case {case}");
                    let placement = enc.placement(order_step).unwrap();
                    assert!(placement.bins_needed() > len, "case {case}");
                }
                Err(FeatureError::SpanBelowResolution { .. }) => assert!(span / order_step < 0.5),
                Err(e) => panic!("case {case}: {e}"),
            }
        }
    }

    #[test]
    fn centre_orders_follow_eq_61() {
        let x = vec![0.0; 1000];
        let enc = encoder(0.5, 3, 0.0);
        let out = enc.encode_normalised(&x, 0.1).unwrap();
        // di = 5 bins, stride 5: bands [0,5), [5,10), [10,15) -> centres 0.25, 0.75, 1.25 orders.
        for (got, want) in out.centre_orders.iter().zip([0.25, 0.75, 1.25]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
    }

    #[test]
    fn gap_and_overlap_strides() {
        assert_eq!(encoder(1.0, 4, -1.0).placement(0.1).unwrap().stride_bins, 20);
        assert_eq!(encoder(1.0, 4, 0.25).placement(0.1).unwrap().stride_bins, 8);
        // 10 * 0.75 = 7.5 rounds to even, like numpy.
        assert_eq!(encoder(1.0, 4, 0.25).placement(0.1).unwrap().bins_per_band, 10);
        assert_eq!(encoder(1.4, 4, 0.25).placement(0.1).unwrap().stride_bins, 10, "14 * 0.75 = 10.5 -> 10");
    }

    #[test]
    fn bands_past_nyquist_name_the_supported_order() {
        let x = vec![0.5; 101]; // orders 0..=10 at 0.1
        let err = encoder(1.0, 20, 0.0).encode_normalised(&x, 0.1).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("10.000"), "{text}");
        assert!(matches!(err, FeatureError::PastNyquist { .. }));
        // exactly fitting is fine: 10 bands of 10 bins need 100 bins.
        assert!(encoder(1.0, 10, 0.0).encode_normalised(&x[..100], 0.1).is_ok());
    }

    #[test]
    fn a_short_and_a_long_record_give_comparable_bands() {
        // A line at order 3.58 on a 1 s and on a 4 s grid lands in the same band.
        let shaft_hz = 29.95;
        for (duration_s, fs) in [(1.0, 12_000.0), (4.0, 12_000.0)] {
            let n = (duration_s * fs) as usize;
            let step = fs / n as f64 / shaft_hz;
            let mut x = vec![0.0; n / 2 + 1];
            x[(3.58 / step).round() as usize] = 1.0;
            let out = encoder(0.4, 20, 0.0).encode_normalised(&x, step).unwrap();
            let hot = out.features.iter().position(|&v| v == 1.0).unwrap();
            assert_eq!(hot, 8, "{duration_s} s: line in band {hot}");
        }
    }

    #[test]
    fn bad_params_name_the_field() {
        for (p, field) in [
            (BandParams::new(0.0, 10, 0.0), "span_orders"),
            (BandParams::new(f64::NAN, 10, 0.0), "span_orders"),
            (BandParams::new(0.5, 0, 0.0), "n_features"),
            (BandParams::new(0.5, 10, 0.5), "overlap"),
            (BandParams::new(0.5, 10, f64::INFINITY), "overlap"),
        ] {
            let err = p.check().unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
        let err = encoder(0.001, 4, 0.0).encode_normalised(&[0.0; 100], 0.1).unwrap_err();
        assert!(matches!(err, FeatureError::SpanBelowResolution { .. }));
    }

    #[test]
    fn checked_params_round_trip_through_json() {
        let enc = encoder(0.44, 100, 0.0);
        let json = serde_json::to_string(&enc).unwrap();
        assert_eq!(serde_json::from_str::<BandValidParams>(&json).unwrap(), enc);
        assert!(serde_json::from_str::<BandValidParams>(r#"{"span_orders":0.4,"n_features":5,"overlap":0.7}"#).is_err());
    }

    fn cwru_orders() -> CharacteristicOrders {
        crate::bearing::BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders()
    }

    fn lines(harmonics: usize, tolerance: f64, background_orders: f64) -> LineValidParams {
        LineParams::new(cwru_orders(), harmonics, tolerance, background_orders).check().unwrap()
    }

    /// The (order, carrier order) of every line feature, listed by hand in the documented order.
    fn reference_orders(o: &CharacteristicOrders, k: usize, shaft: bool) -> Vec<(f64, f64)> {
        let mut expected: Vec<(f64, f64)> = Vec::new();
        expected.extend((1..=k).map(|h| (h as f64 * o.bpfo, h as f64 * o.bpfo)));
        for h in 1..=k {
            let c = h as f64 * o.bpfi;
            expected.extend([(c, c), (c - 1.0, c), (c + 1.0, c)]);
        }
        expected.extend((1..=k).map(|h| (h as f64 * o.two_bsf, h as f64 * o.two_bsf)));
        if shaft {
            expected.extend([(o.ftf, o.ftf), (1.0, 1.0), (2.0, 2.0)]);
        }
        expected
    }

    /// The obvious definition: the expected orders listed by hand, every bin tested for membership of a line's
    /// window and background, the median by sorting a copy.
    #[allow(clippy::too_many_arguments)]
    fn reference_lines(
        x: &[f64],
        step: f64,
        o: &CharacteristicOrders,
        k: usize,
        tol: f64,
        bg: f64,
        shaft: bool,
    ) -> Vec<f64> {
        reference_orders(o, k, shaft)
            .iter()
            .map(|&(order, carrier)| {
                let hw = tol * carrier;
                let nearest = ((order / step).round() as i64).max(1);
                let lo = (((order - hw) / step).floor() as i64).max(1).min(nearest);
                let hi = (((order + hw) / step).ceil() as i64).max(nearest);
                let nb = ((bg / step).round() as i64).max(1);
                let mut peak = f64::NEG_INFINITY;
                let mut background = Vec::new();
                for (i, &v) in x.iter().enumerate() {
                    let i = i as i64;
                    if i >= lo && i <= hi {
                        peak = peak.max(v);
                    } else if i >= 1 && ((i >= lo - nb && i < lo) || (i > hi && i <= hi + nb)) {
                        background.push(v);
                    }
                }
                background.sort_by(|a, b| a.partial_cmp(b).unwrap());
                let n = background.len();
                let median =
                    if n % 2 == 1 { background[n / 2] } else { (background[n / 2 - 1] + background[n / 2]) / 2.0 };
                ((peak + LINE_EPS) / (median + LINE_EPS)).ln()
            })
            .collect()
    }

    #[test]
    fn lines_match_reference_over_many_grids() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let o = cwru_orders();
        for case in 0..200 {
            let len = rng.random_range(200..4000);
            let x: Vec<f64> = (0..len).map(|_| rng.random::<f64>()).collect();
            let step = rng.random_range(0.005..0.1);
            let k = rng.random_range(1..6);
            let tol = rng.random_range(0.005..0.1);
            let bg = rng.random_range(0.05..2.5);
            let shaft = case % 2 == 0;
            let enc = LineParams::new(o, k, tol, bg).shaft_lines(shaft).check().unwrap();
            match enc.encode_normalised(&x, step) {
                Ok(got) => {
                    assert_eq!(got.features.len(), enc.n_features(), "case {case}");
                    let want = reference_lines(&x, step, &o, k, tol, bg, shaft);
                    assert_eq!(want.len(), got.features.len(), "case {case}: shaft lines {shaft}");
                    if let Some(i) = (0..want.len()).find(|&i| got.features[i] != want[i]) {
                        panic!(
                            "case {case}: len {len} step {step} shaft lines {shaft}: first differing line {i}: {} vs {}",
                            got.features[i], want[i]
                        );
                    }
                    assert!(enc.highest_order(step).unwrap() <= (len - 1) as f64 * step + 1e-9, "case {case}");
                }
                Err(FeatureError::PastNyquist { needed_order, max_order }) => {
                    assert!(needed_order > max_order, "case {case}");
                    assert!(enc.highest_order(step).unwrap() > max_order, "case {case}");
                }
                Err(e) => panic!("case {case}: {e}"),
            }
        }
    }

    /// Seeded flat noise with a line (and its harmonics) at `order` shifted by `slip`.
    fn spectrum_with_line(order: Option<f64>, slip: f64, step: f64, seed: u64) -> Vec<f64> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut x: Vec<f64> = (0..(40.0 / step) as usize).map(|_| rng.random_range(0.0..0.1)).collect();
        if let Some(order) = order {
            for h in 1..=3 {
                x[(h as f64 * order * (1.0 + slip) / step).round() as usize] = 1.0 / h as f64;
            }
        }
        x
    }

    #[test]
    fn a_slipped_fault_line_lights_its_own_features_on_any_window_length() {
        let o = cwru_orders();
        let enc = lines(3, 0.03, 1.0);
        // Features 0..3 are BPFO x 1..3, 3..12 BPFI x h with sidebands (carriers at 3, 6, 9).
        for step in [1.0 / 29.95, 0.5 / 29.95, 0.25 / 29.95] {
            for (seed, slip) in [(1, 0.0), (2, 0.02), (3, -0.02)] {
                let healthy = enc.encode_normalised(&spectrum_with_line(None, 0.0, step, seed), step).unwrap().features;
                let outer = enc.encode_normalised(&spectrum_with_line(Some(o.bpfo), slip, step, seed), step).unwrap();
                let inner = enc.encode_normalised(&spectrum_with_line(Some(o.bpfi), slip, step, seed), step).unwrap();
                for h in 0..3 {
                    assert!(outer.features[h] > healthy[h] + 1.0, "step {step} slip {slip} BPFO x{}", h + 1);
                    assert!(
                        inner.features[3 + 3 * h] > healthy[3 + 3 * h] + 1.0,
                        "step {step} slip {slip} BPFI x{}",
                        h + 1
                    );
                }
                // BPFO x 3 (10.75) falls within 3 % of BPFI x 2 (10.83): only the first BPFI line is BPFO-free.
                assert!(outer.features[3] < healthy[3] + 1.0, "step {step}: BPFO is not BPFI");
                assert!((outer.centre_orders[0] - o.bpfo).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_line_params_name_the_field() {
        let o = cwru_orders();
        for (p, field) in [
            (LineParams::new(o, 0, 0.03, 1.0), "harmonics"),
            (LineParams::new(o, 3, 0.0, 1.0), "tolerance"),
            (LineParams::new(o, 3, f64::NAN, 1.0), "tolerance"),
            (LineParams::new(o, 3, 0.03, 0.0), "background_orders"),
            (LineParams::new(CharacteristicOrders { bpfi: -1.0, ..o }, 3, 0.03, 1.0), "orders.bpfi"),
        ] {
            let err = p.check().unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
        let err = lines(3, 0.03, 1.0).encode_normalised(&[0.0; 100], 0.1).unwrap_err();
        assert!(matches!(err, FeatureError::PastNyquist { .. }), "{err}");
        assert!(matches!(
            lines(3, 0.03, 1.0).encode_normalised(&[0.0; 100], 0.0),
            Err(FeatureError::BadOrderStep { .. })
        ));
    }

    #[test]
    fn encoder_specs_read_old_band_json_and_round_trip_both_kinds() {
        let old: EncoderParams = serde_json::from_str(r#"{"span_orders":0.4,"n_features":5,"overlap":0.1}"#).unwrap();
        assert_eq!(old, EncoderParams::Bands(BandParams::new(0.4, 5, 0.1)));
        let line: EncoderParams = LineParams::new(cwru_orders(), 4, 0.03, 1.0).into();
        let json = serde_json::to_string(&line).unwrap();
        assert_eq!(serde_json::from_str::<EncoderParams>(&json).unwrap(), line);
        assert_eq!(line.kind(), EncoderKind::Lines);
        for encoder in [old.check().unwrap(), line.check().unwrap()] {
            let bytes = postcard::to_allocvec(&encoder).unwrap();
            assert_eq!(postcard::from_bytes::<EncoderValidParams>(&bytes).unwrap(), encoder);
        }
        assert!(serde_json::from_str::<EncoderParams>(r#"{"span_orders":0.4,"n_features":5}"#).is_err());
    }

    /// The layout names every feature with the order the hand-written reference reads there, bit for bit, and the
    /// encoder reports each feature at its layout's order: the features and their names cannot drift apart.
    #[test]
    fn the_layout_names_what_each_feature_reads() {
        use CharacteristicLine::{Bpfi, Bpfo, Ftf, Shaft1x, Shaft2x, TwoBsf};
        let o = cwru_orders();
        let x = spectrum_with_line(None, 0.0, 0.02, 5);
        for k in 1..=4 {
            for shaft in [true, false] {
                let enc = LineParams::new(o, k, 0.02, 0.5).shaft_lines(shaft).check().unwrap();
                let layout = enc.layout();
                assert_eq!(layout.len(), enc.n_features(), "k {k}");
                let named: Vec<(f64, f64)> = layout.iter().map(|f| (f.order(&o), f.carrier_order(&o))).collect();
                assert_eq!(named, reference_orders(&o, k, shaft), "k {k}, shaft lines {shaft}");
                let encoded = enc.encode_normalised(&x, 0.02).unwrap();
                let orders: Vec<f64> = layout.iter().map(|f| f.order(&o)).collect();
                assert_eq!(encoded.centre_orders, orders, "k {k}, shaft lines {shaft}");
                assert_eq!(layout[0], LineFeature::carrier(Bpfo, 1));
                assert_eq!(layout[k + 1], LineFeature { line: Bpfi, harmonic: 1, sideband: Sideband::Lower });
                assert_eq!(layout[4 * k], LineFeature::carrier(TwoBsf, 1));
                let tail: Vec<CharacteristicLine> = layout[5 * k..].iter().map(|f| f.line).collect();
                assert_eq!(tail, if shaft { vec![Ftf, Shaft1x, Shaft2x] } else { vec![] });
            }
        }
    }

    #[test]
    fn the_cwru_ball_line_conflicts_with_the_outer_race_shaft_sideband() {
        // 2 x BSF = 4.713 orders, BPFO + 1x = 4.585: 0.128 orders apart, closer than 2 % slip of each carrier
        // (0.166) plus two bins of a 1 s window at 1797 rpm.
        let o = cwru_orders();
        let step = 60.0 / 1797.0;
        let conflicts = ball_line_conflicts(&o, 1, BEARING_SLIP, step);
        let first = conflicts.first().expect("the CWRU drive-end ball line conflicts");
        assert_eq!(first.race, LineFeature { line: CharacteristicLine::Bpfo, harmonic: 1, sideband: Sideband::Upper });
        assert!((first.separation_orders - (o.two_bsf - o.bpfo - 1.0)).abs() < 1e-12, "{first:?}");
        assert!((first.needed_orders - (0.02 * (o.two_bsf + o.bpfo) + 2.0 * step)).abs() < 1e-12, "{first:?}");
        assert!(conflicts.iter().all(|c| c.ball_harmonic == 1 && c.separation_orders < c.needed_orders));
        // With no slip and fine bins the lines are apart.
        assert!(ball_line_conflicts(&o, 1, 0.0, 1e-3).is_empty());
        let text = first.describe(1.0, 1797.0);
        for part in
            ["2 x BSF (4.713 orders)", "0.129 orders from bpfo x1 +1x (4.585 orders)", "1 s windows at 1797 rpm"]
        {
            assert!(text.contains(part), "{part}: {text}");
        }
    }

    #[test]
    fn a_bearing_whose_ball_line_stands_apart_has_no_conflict() {
        // Z = 8, d / D = 0.25: 2 x BSF = 3.75 orders, between BPFO = 3.0 and BPFO + 1x = 4.0 and below BPFI - 1x = 4.0.
        let o = crate::bearing::BearingGeometry::new(8, 10e-3, 40e-3, 0.0).unwrap().characteristic_orders();
        assert!(ball_line_conflicts(&o, 1, BEARING_SLIP, 1.0 / 30.0).is_empty());
        // The 6203's 2 x BSF (3.99) sits 1.2 % from BPFI - 1x and 1.5 % from BPFO + 1x.
        let b6203 = crate::bearing::BearingGeometry::preset("6203").unwrap().characteristic_orders();
        let races: Vec<LineFeature> =
            ball_line_conflicts(&b6203, 1, BEARING_SLIP, 1.0 / 25.0).iter().map(|c| c.race).collect();
        assert_eq!(
            races,
            [
                LineFeature { line: CharacteristicLine::Bpfi, harmonic: 1, sideband: Sideband::Lower },
                LineFeature { line: CharacteristicLine::Bpfo, harmonic: 1, sideband: Sideband::Upper },
            ]
        );
    }

    #[test]
    fn ball_line_conflicts_match_every_pair_of_the_encoder_layout() {
        // Reference: every BPFO and BPFI harmonic of a 20-harmonic line encoder's layout, on it and +-1x, against
        // every 2 x BSF harmonic.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
        for _ in 0..300 {
            let z = rng.random_range(5..16);
            let ratio = rng.random_range(0.1..0.4);
            let o = crate::bearing::BearingGeometry::new(z, ratio * 0.05, 0.05, 0.0).unwrap().characteristic_orders();
            let (slip, step, k) = (rng.random_range(0.0..0.05), rng.random_range(0.005..0.1), rng.random_range(1..4));
            let layout = LineParams::new(o, 20, 0.01, 1.0).check().unwrap().layout();
            let mut expected: Vec<(usize, LineFeature)> = Vec::new();
            for h in 1..=k {
                let b = h as f64 * o.two_bsf;
                let carriers = layout.iter().filter(|f| {
                    matches!(f.line, CharacteristicLine::Bpfo | CharacteristicLine::Bpfi)
                        && f.sideband == Sideband::None
                });
                for c in carriers {
                    for sideband in [Sideband::None, Sideband::Lower, Sideband::Upper] {
                        let f = LineFeature { sideband, ..*c };
                        if (b - f.order(&o)).abs() < slip * (b + f.carrier_order(&o)) + 2.0 * step {
                            expected.push((h, f));
                        }
                    }
                }
            }
            let mut got: Vec<(usize, LineFeature)> =
                ball_line_conflicts(&o, k, slip, step).iter().map(|c| (c.ball_harmonic, c.race)).collect();
            let key = |p: &(usize, LineFeature)| (p.0, p.1.line, p.1.harmonic, p.1.sideband as u8);
            expected.sort_by_key(key);
            got.sort_by_key(key);
            assert_eq!(got, expected, "z {z} ratio {ratio} slip {slip} step {step} k {k}");
        }
    }

    #[test]
    fn line_and_encoder_names_serialise_as_their_strings() {
        let names: Vec<&str> = CharacteristicLine::ALL.iter().map(|l| l.as_str()).collect();
        assert_eq!(names, ["bpfo", "bpfi", "two_bsf", "ftf", "shaft_1x", "shaft_2x"]);
        for line in CharacteristicLine::ALL {
            let json = serde_json::to_string(&line).unwrap();
            assert_eq!(json, format!("\"{line}\""));
            assert_eq!(serde_json::from_str::<CharacteristicLine>(&json).unwrap(), line);
        }
        let sidebands: Vec<String> = [Sideband::None, Sideband::Lower, Sideband::Upper]
            .iter()
            .map(|s| serde_json::to_string(s).unwrap())
            .collect();
        assert_eq!(sidebands, ["\"none\"", "\"lower\"", "\"upper\""]);
        use clap::ValueEnum;
        for kind in EncoderKind::value_variants() {
            let name = kind.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(serde_json::to_string(kind).unwrap(), format!("\"{name}\""));
        }
    }
}
