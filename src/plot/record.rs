//! One record's envelope spectrum as a picture, from the numbers `dsp` and the line encoder give: what
//! `spall envelope --plot` draws.

use super::markers::{bearing_markers, line_markers};
use super::spectrum::{band_description, Caption, Spectrum, SpectrumFigure, SpectrumPlotParams};
use super::PlotError;
use crate::bearing::CharacteristicOrders;
use crate::dsp::EnvelopeSpectrum;
use crate::features::LineValidParams;

/// Highest order drawn when no line sets it.
pub const DEFAULT_MAX_ORDER: f64 = 20.0;

/// Which of the bearing's lines a picture marks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MarkedLines<'a> {
    None,
    /// Harmonics 1-3 of the fault lines and the shaft lines, without ratios (the record is too short to read them).
    Orders(CharacteristicOrders),
    /// The lines this encoder reads, each with the peak-to-background it measures on the spectrum.
    Encoder(&'a LineValidParams),
}

/// A record's envelope spectrum (its normalised amplitude, eq. 59) with its marked lines.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopePicture<'a> {
    pub title: &'a str,
    pub spectrum: &'a EnvelopeSpectrum,
    pub sample_rate_hz: f64,
    pub lines: MarkedLines<'a>,
    /// Highest order drawn; default the encoder's reach rounded up to a whole order, or [`DEFAULT_MAX_ORDER`], and
    /// never past the spectrum's last bin.
    pub max_order: Option<f64>,
    pub caption: Caption,
}

impl EnvelopePicture<'_> {
    /// The highest order the picture draws.
    pub fn max_order(&self) -> Result<f64, PlotError> {
        let step = self.spectrum.order_step();
        let wanted = match (self.max_order, self.lines) {
            (Some(order), _) => order,
            (None, MarkedLines::Encoder(encoder)) => {
                encoder.highest_order(step).map_err(|source| PlotError::LineEncoder { source })?.ceil()
            }
            (None, _) => DEFAULT_MAX_ORDER,
        };
        Ok(wanted.min(self.spectrum.max_order()))
    }

    /// The picture as a standalone SVG document.
    pub fn render(&self) -> Result<String, PlotError> {
        let max_order = self.max_order()?;
        let plot = SpectrumPlotParams::new(max_order).check()?;
        let markers = match self.lines {
            MarkedLines::None => Vec::new(),
            MarkedLines::Orders(orders) => bearing_markers(&orders, 3, true, max_order)?,
            MarkedLines::Encoder(encoder) => line_markers(encoder, self.spectrum, max_order)?,
        };
        // Only the drawn part of the spectrum is handed over: a 10-minute record has millions of bins.
        let step = self.spectrum.order_step();
        #[allow(clippy::cast_possible_truncation, reason = "a saturating cast: min() keeps it within the spectrum")]
        let drawn = ((max_order / step).ceil() as usize + 2).min(self.spectrum.normalised.len());
        let figure = SpectrumFigure {
            title: self.title.to_string(),
            band: band_description(self.spectrum.band.as_ref(), self.sample_rate_hz),
            amplitude_label: "normalised envelope amplitude".to_string(),
            shaft_hz: Some(self.spectrum.shaft_hz),
            spectrum: Spectrum::uniform(step, self.spectrum.normalised[..drawn].to_vec())?,
            markers,
            caption: self.caption.clone(),
        };
        plot.render(&figure)
    }
}
