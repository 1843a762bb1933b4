//! The bearing's characteristic lines as [`Marker`]s, and their peak-to-background read by the line encoder.

use super::spectrum::{LineName, Marker};
use super::PlotError;
use crate::bearing::CharacteristicOrders;
use crate::dsp::EnvelopeSpectrum;
use crate::features::LineValidParams;

/// Markers at harmonics `1..=harmonics` of BPFO, of BPFI with its two shaft sidebands (BPFI x h -+ 1x) and of
/// 2 x BSF, and (with `shaft_lines`) at FTF, 1x and 2x: every one up to `max_order`, in that order. The same lines,
/// at the same orders, as the line encoder reads (`features::LineParams`).
pub fn bearing_markers(
    orders: &CharacteristicOrders,
    harmonics: u32,
    shaft_lines: bool,
    max_order: f64,
) -> Result<Vec<Marker>, PlotError> {
    let mut lines: Vec<(LineName, u32, f64)> = Vec::new();
    for h in 1..=harmonics {
        lines.push((LineName::Bpfo, h, f64::from(h) * orders.bpfo));
    }
    for h in 1..=harmonics {
        let c = f64::from(h) * orders.bpfi;
        lines.extend([
            (LineName::Bpfi, h, c),
            (LineName::BpfiLowerSideband, h, c - 1.0),
            (LineName::BpfiUpperSideband, h, c + 1.0),
        ]);
    }
    for h in 1..=harmonics {
        lines.push((LineName::TwoBsf, h, f64::from(h) * orders.two_bsf));
    }
    if shaft_lines {
        lines.extend([(LineName::Ftf, 1, orders.ftf), (LineName::Shaft, 1, 1.0), (LineName::Shaft, 2, 2.0)]);
    }
    lines
        .into_iter()
        // A sideband of a line below 1x would sit at a negative order: there is none to mark.
        .filter(|&(_, _, order)| order > 0.0 && order <= max_order)
        .map(|(line, h, order)| Marker::new(line, h, order))
        .collect()
}

/// The markers of every line `encoder` reads (its harmonics, its shaft lines), each with the peak-to-background the
/// encoder measures on `spectrum`'s normalised amplitude, up to `max_order`.
///
/// The line encoder gives `ln(peak / background)` at each line's order (`EncodedFeatures::centre_orders`); each
/// marker takes the feature read at its own order, so no marker depends on the order the features come in.
pub fn line_markers(
    encoder: &LineValidParams,
    spectrum: &EnvelopeSpectrum,
    max_order: f64,
) -> Result<Vec<Marker>, PlotError> {
    let p = encoder.params();
    let encoded = encoder
        .encode_normalised(&spectrum.normalised, spectrum.order_step())
        .map_err(|source| PlotError::LineEncoder { source })?;
    let harmonics = u32::try_from(p.harmonics).unwrap_or(u32::MAX);
    bearing_markers(&p.orders, harmonics, p.shaft_lines, max_order)?
        .into_iter()
        .map(|marker| {
            let same_order = |c: &f64| (c - marker.order()).abs() <= 1e-9 * marker.order().max(1.0);
            match encoded.centre_orders.iter().position(same_order) {
                Some(i) => marker.with_peak_to_background(encoded.features[i].exp()),
                None => Ok(marker),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bearing::BearingGeometry;

    fn cwru() -> CharacteristicOrders {
        BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders()
    }

    #[test]
    fn markers_stop_at_the_highest_order() {
        let o = cwru();
        let all = bearing_markers(&o, 3, true, 100.0).unwrap();
        assert_eq!(all.len(), 3 + 9 + 3 + 3);
        let low = bearing_markers(&o, 3, true, 5.0).unwrap();
        let names: Vec<(LineName, u32)> = low.iter().map(|m| (m.line(), m.harmonic())).collect();
        assert_eq!(
            names,
            [
                (LineName::Bpfo, 1),
                (LineName::BpfiLowerSideband, 1),
                (LineName::TwoBsf, 1),
                (LineName::Ftf, 1),
                (LineName::Shaft, 1),
                (LineName::Shaft, 2)
            ]
        );
        assert!(bearing_markers(&o, 2, false, 100.0).unwrap().iter().all(|m| m.line() != LineName::Shaft));
    }

    /// A spectrum with one strong line at BPFI: its marker reads far above its background, the others near 1.
    #[test]
    fn line_markers_carry_the_encoders_ratios() {
        let o = cwru();
        let order_step = 0.01;
        let mut normalised = vec![0.01; 3000];
        let bpfi_bin = (o.bpfi / order_step).round() as usize;
        normalised[bpfi_bin] = 1.0;
        let spectrum = EnvelopeSpectrum {
            frequency_step_hz: order_step * 30.0,
            shaft_hz: 30.0,
            amplitude: normalised.clone(),
            normalised,
            band: None,
        };
        let encoder = crate::features::LineParams::new(o, 2, 0.02, 1.0).check().unwrap();
        let markers = line_markers(&encoder, &spectrum, 20.0).unwrap();
        assert_eq!(markers.len(), bearing_markers(&o, 2, true, 20.0).unwrap().len());
        for m in &markers {
            let ratio = m.peak_to_background().expect("every line the encoder reads has a ratio");
            if m.line() == LineName::Bpfi && m.harmonic() == 1 {
                assert!((ratio - 100.0).abs() < 0.1, "{m:?}");
            } else {
                assert!((ratio - 1.0).abs() < 1e-6, "{m:?}");
            }
        }
        let short = EnvelopeSpectrum { amplitude: vec![0.0; 100], normalised: vec![0.0; 100], ..spectrum };
        assert!(matches!(line_markers(&encoder, &short, 20.0), Err(PlotError::LineEncoder { .. })));
    }
}
