//! A diagnosis as a picture: the evidence spectrum of its answer (the record's mean over windows, or one window's)
//! in shaft orders up to the highest order the model reads, the band it was demodulated in, a marker at every line
//! the evidence encoder read, labelled with its peak-to-background, and the label and scores in the caption: what
//! `spall diagnose --plot` writes and `POST /v1/diagnose` answers with `Accept: image/svg+xml` or `include=plot`.
//!
//! Everything comes from the answer itself ([`RecordDiagnosis::evidence`]), so the picture shows the same numbers
//! as the JSON beside it: a marker's ratio is the evidence's `line_features[].peak_to_background`.

use super::spectrum::{
    band_description, Caption, LineName, Marker, Score, Spectrum, SpectrumFigure, SpectrumPlotParams,
};
use super::PlotError;
use crate::diagnosis::{Evidence, LineFeatureEvidence, RecordDiagnosis};
use crate::dsp::DemodulationBand;
use crate::features::{CharacteristicLine, Sideband};

/// The marker a line feature is drawn as; `None` for a sideband of a line other than BPFI (no encoder reads one).
pub fn feature_marker(feature: &LineFeatureEvidence) -> Option<Result<Marker, PlotError>> {
    let f = feature.feature;
    let harmonic = u32::try_from(f.harmonic).ok()?;
    let (line, harmonic) = match (f.line, f.sideband) {
        (CharacteristicLine::Bpfo, Sideband::None) => (LineName::Bpfo, harmonic),
        (CharacteristicLine::Bpfi, Sideband::None) => (LineName::Bpfi, harmonic),
        (CharacteristicLine::Bpfi, Sideband::Lower) => (LineName::BpfiLowerSideband, harmonic),
        (CharacteristicLine::Bpfi, Sideband::Upper) => (LineName::BpfiUpperSideband, harmonic),
        (CharacteristicLine::TwoBsf, Sideband::None) => (LineName::TwoBsf, harmonic),
        (CharacteristicLine::Ftf, Sideband::None) => (LineName::Ftf, harmonic),
        (CharacteristicLine::Shaft1x, Sideband::None) => (LineName::Shaft, harmonic),
        (CharacteristicLine::Shaft2x, Sideband::None) => (LineName::Shaft, 2 * harmonic),
        _ => return None,
    };
    Some(Marker::new(line, harmonic, feature.order).and_then(|m| m.with_peak_to_background(feature.peak_to_background)))
}

/// The demodulation band(s) of the evidence's windows in words: one band, or the range of the bands a kurtogram
/// chose window by window.
fn bands_description(bands: &[DemodulationBand], sample_rate_hz: f64) -> String {
    let Some(first) = bands.first() else { return band_description(None, sample_rate_hz) };
    if bands.iter().all(|b| b == first) {
        return band_description(Some(first), sample_rate_hz);
    }
    let edges = |b: &DemodulationBand| (b.centre_hz - b.bandwidth_hz / 2.0, b.centre_hz + b.bandwidth_hz / 2.0);
    let lowest = bands.iter().map(|b| edges(b).0).fold(f64::INFINITY, f64::min).max(0.0);
    let highest = bands.iter().map(|b| edges(b).1).fold(f64::NEG_INFINITY, f64::max).min(sample_rate_hz / 2.0);
    format!("demodulation bands: chosen per window ({} windows), within {lowest:.0}–{highest:.0} Hz", bands.len())
}

/// The caption: the label and scores, the record, the severity when computed and the warnings' codes.
fn caption(diagnosis: &RecordDiagnosis, evidence: &Evidence) -> Caption {
    let (verdict, scores) = match evidence.window.and_then(|w| diagnosis.windows.iter().find(|d| d.index == w)) {
        Some(window) => {
            (format!("{} (window {}, from {:.2} s)", window.label, window.index, window.start_s), &window.scores)
        }
        None => (diagnosis.label.to_string(), &diagnosis.scores),
    };
    let scores = scores.iter().map(|(label, &value)| Score { label: label.to_string(), value }).collect();
    let mut notes = vec![format!(
        "{:.0} Hz, {:.1} rpm, {:.2} s in {} windows of {:.2} s",
        diagnosis.sample_rate_hz,
        diagnosis.shaft_speed_rpm,
        diagnosis.duration_s,
        diagnosis.windows.len(),
        diagnosis.window_s
    )];
    if let Some(s) = &diagnosis.severity {
        let zone = s.zone.map(|z| format!(", ISO 20816-3 zone {z:?}")).unwrap_or_default();
        notes.push(format!(
            "velocity r.m.s. {:.2} mm/s ({:.0}–{:.0} Hz){zone}; acceleration r.m.s. {:.3} {}, peak {:.3} {}",
            s.velocity_rms_mm_s,
            s.band_hz[0],
            s.band_hz[1],
            s.acceleration_rms,
            s.unit.as_str(),
            s.acceleration_peak,
            s.unit.as_str()
        ));
    }
    if !diagnosis.warnings.is_empty() {
        let codes: Vec<&str> = diagnosis.warnings.iter().map(|w| w.code.as_str()).collect();
        notes.push(format!("warnings: {}", codes.join(", ")));
    }
    Caption { verdict: Some(verdict), scores, notes }
}

/// The picture of `diagnosis` (which must carry its evidence: diagnose with `DiagnoseOptions::evidence`), titled
/// `title` (e.g. the file's name), as a standalone SVG document.
pub fn diagnosis_svg(title: &str, diagnosis: &RecordDiagnosis) -> Result<String, PlotError> {
    let evidence = diagnosis.evidence.as_ref().ok_or(PlotError::NoEvidence)?;
    let spectrum = Spectrum::new(evidence.orders.clone(), evidence.amplitude.clone())?;
    let max_order = evidence.orders.last().copied().unwrap_or(0.0);
    let plot = SpectrumPlotParams::new(max_order).check()?;
    let markers = evidence
        .line_features
        .iter()
        .filter(|f| f.order > 0.0 && f.order <= max_order)
        .filter_map(feature_marker)
        .collect::<Result<Vec<_>, _>>()?;
    let scope = match evidence.window {
        Some(w) => format!("window {w} of {}", diagnosis.windows.len()),
        None => format!("mean over {} windows", diagnosis.windows.len()),
    };
    let figure = SpectrumFigure {
        title: format!("{title} — {scope}"),
        band: bands_description(&evidence.demodulation_bands, diagnosis.sample_rate_hz),
        amplitude_label: "normalised envelope amplitude".to_string(),
        shaft_hz: Some(diagnosis.shaft_speed_rpm / 60.0),
        spectrum,
        markers,
        caption: caption(diagnosis, evidence),
    };
    plot.render(&figure)
}
