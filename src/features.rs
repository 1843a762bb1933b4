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

use serde::{Deserialize, Serialize};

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

/// Unchecked encoder settings (linfa style: build, then `check`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderParams {
    /// Width of one band in shaft orders (the thesis' Δf_nh).
    pub span_orders: f64,
    /// Number of bands N.
    pub n_features: usize,
    /// Overlap σ of neighbouring bands as a fraction of the span: below 0.5; negative values leave gaps.
    pub overlap: f64,
}

impl Default for EncoderParams {
    /// The thesis' best Paderborn encoder was span 0.48, overlap -1.0; 44 bands then reach about order 42.
    fn default() -> Self {
        Self { span_orders: 0.48, n_features: 44, overlap: -1.0 }
    }
}

impl EncoderParams {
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

    pub fn check(self) -> Result<BandEncoder, FeatureError> {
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
        Ok(BandEncoder { params: self })
    }
}

/// Checked encoder settings, ready to encode spectra.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "EncoderParams", into = "EncoderParams")]
pub struct BandEncoder {
    params: EncoderParams,
}

impl TryFrom<EncoderParams> for BandEncoder {
    type Error = FeatureError;
    fn try_from(p: EncoderParams) -> Result<Self, Self::Error> {
        p.check()
    }
}

impl From<BandEncoder> for EncoderParams {
    fn from(e: BandEncoder) -> Self {
        e.params
    }
}

/// Where the bands fall on one spectrum's bins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BandLayout {
    /// Bins per band, `di`.
    pub bins_per_band: usize,
    /// Distance in bins from one band's start to the next, `round(di (1 - overlap))`.
    pub stride_bins: usize,
    pub n_features: usize,
}

impl BandLayout {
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

impl BandEncoder {
    pub fn params(&self) -> EncoderParams {
        self.params
    }

    pub fn n_features(&self) -> usize {
        self.params.n_features
    }

    /// Band positions on a spectrum whose bins are `order_step` orders apart.
    pub fn layout(&self, order_step: f64) -> Result<BandLayout, FeatureError> {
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
        let bins_per_band = bins as usize;
        // overlap < 0.5 makes di (1 - overlap) > di / 2 >= 0.5, which rounds to at least 1.
        let stride_bins = ((bins_per_band as f64) * (1.0 - self.params.overlap)).round_ties_even().max(1.0) as usize;
        Ok(BandLayout { bins_per_band, stride_bins, n_features: self.params.n_features })
    }

    /// The highest order this encoder reads on a spectrum with this bin spacing.
    pub fn highest_order(&self, order_step: f64) -> Result<f64, FeatureError> {
        let layout = self.layout(order_step)?;
        Ok(layout.bins_needed().saturating_sub(1) as f64 * order_step)
    }

    /// Encode a normalised spectrum given as amplitudes with their bin spacing in orders.
    pub fn encode_normalised(&self, normalised: &[f64], order_step: f64) -> Result<EncodedFeatures, FeatureError> {
        let layout = self.layout(order_step)?;
        let needed = layout.bins_needed();
        if needed > normalised.len() {
            return Err(FeatureError::PastNyquist {
                needed_order: (needed - 1) as f64 * order_step,
                max_order: normalised.len().saturating_sub(1) as f64 * order_step,
            });
        }
        let mut centre_orders = Vec::with_capacity(layout.n_features);
        let mut features = Vec::with_capacity(layout.n_features);
        for n in 0..layout.n_features {
            let start = n * layout.stride_bins;
            let end = start + layout.bins_per_band;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn encoder(span: f64, n: usize, overlap: f64) -> BandEncoder {
        EncoderParams::new(span, n, overlap).check().unwrap()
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
                    let layout = enc.layout(order_step).unwrap();
                    assert!(layout.bins_needed() > len, "case {case}");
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
        assert_eq!(encoder(1.0, 4, -1.0).layout(0.1).unwrap().stride_bins, 20);
        assert_eq!(encoder(1.0, 4, 0.25).layout(0.1).unwrap().stride_bins, 8);
        // 10 * 0.75 = 7.5 rounds to even, like numpy.
        assert_eq!(encoder(1.0, 4, 0.25).layout(0.1).unwrap().bins_per_band, 10);
        assert_eq!(encoder(1.4, 4, 0.25).layout(0.1).unwrap().stride_bins, 10, "14 * 0.75 = 10.5 -> 10");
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
            (EncoderParams::new(0.0, 10, 0.0), "span_orders"),
            (EncoderParams::new(f64::NAN, 10, 0.0), "span_orders"),
            (EncoderParams::new(0.5, 0, 0.0), "n_features"),
            (EncoderParams::new(0.5, 10, 0.5), "overlap"),
            (EncoderParams::new(0.5, 10, f64::INFINITY), "overlap"),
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
        assert_eq!(serde_json::from_str::<BandEncoder>(&json).unwrap(), enc);
        assert!(serde_json::from_str::<BandEncoder>(r#"{"span_orders":0.4,"n_features":5,"overlap":0.7}"#).is_err());
    }
}
