//! The envelope spectrum in shaft orders as an SVG figure: the trace, a marker at each characteristic line with a
//! label giving the line, its order and its peak-to-background, the demodulation band in the title, and a caption
//! with the verdict and scores.
//!
//! Layout, top to bottom: title and band; the label rows (each label sits above its marker, in the first row where
//! it does not overlap a neighbour, with a dotted leader down to the marker); the plot (marker lines under the
//! trace, so no line hides a peak; a faint grid at every whole order, which is the shaft's 1x, 2x, 3x, ... comb);
//! the order axis; the caption. The trace is reduced to the largest and smallest value of each pixel column, so
//! peaks survive and the file stays small whatever the spectrum's length.

use super::svg::{px, text_width_px, Anchor, Svg, TextRun, TextStyle};
use super::PlotError;

/// A spectrum to draw: amplitudes at increasing shaft orders.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    orders: Vec<f64>,
    amplitude: Vec<f64>,
}

impl Spectrum {
    /// At least two points, one amplitude per order, all finite, orders increasing from 0 or more.
    pub fn new(orders: Vec<f64>, amplitude: Vec<f64>) -> Result<Self, PlotError> {
        if orders.len() != amplitude.len() {
            return Err(PlotError::LengthMismatch { orders: orders.len(), amplitudes: amplitude.len() });
        }
        if orders.len() < 2 {
            return Err(PlotError::TooFewPoints { points: orders.len() });
        }
        for (what, values) in [("spectrum order", &orders), ("spectrum amplitude", &amplitude)] {
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(PlotError::NonFinite { what, index, value: values[index] });
            }
        }
        if orders[0] < 0.0 {
            return Err(PlotError::OrdersNotIncreasing { index: 0, value: orders[0] });
        }
        if let Some(index) = orders.windows(2).position(|w| w[1] <= w[0]) {
            return Err(PlotError::OrdersNotIncreasing { index: index + 1, value: orders[index + 1] });
        }
        Ok(Self { orders, amplitude })
    }

    /// Amplitudes on a uniform grid `0, step, 2 step, ...` (an FFT's bins in orders).
    pub fn uniform(order_step: f64, amplitude: Vec<f64>) -> Result<Self, PlotError> {
        if !(order_step.is_finite() && order_step > 0.0) {
            return Err(PlotError::InvalidParam {
                field: "order_step",
                expected: "a finite positive number",
                value: order_step,
            });
        }
        Self::new((0..amplitude.len()).map(|i| i as f64 * order_step).collect(), amplitude)
    }

    pub fn orders(&self) -> &[f64] {
        &self.orders
    }

    pub fn amplitude(&self) -> &[f64] {
        &self.amplitude
    }
}

/// Which characteristic line a marker stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LineName {
    /// Ball pass frequency, outer race.
    Bpfo,
    /// Ball pass frequency, inner race.
    Bpfi,
    /// BPFI x h - 1x: the load zone's modulation of an inner race fault.
    BpfiLowerSideband,
    /// BPFI x h + 1x.
    BpfiUpperSideband,
    /// Twice the ball spin frequency, the rate a ball defect strikes the races.
    TwoBsf,
    /// Cage (fundamental train) frequency.
    Ftf,
    /// The shaft's running speed, 1x; harmonic h is the h x line.
    Shaft,
}

impl LineName {
    /// The name used in `data-line` attributes and JSON (`lines[].line` for the lines diagnosis reads).
    pub fn as_str(self) -> &'static str {
        match self {
            LineName::Bpfo => "bpfo",
            LineName::Bpfi => "bpfi",
            LineName::BpfiLowerSideband => "bpfi_minus_1x",
            LineName::BpfiUpperSideband => "bpfi_plus_1x",
            LineName::TwoBsf => "two_bsf",
            LineName::Ftf => "ftf",
            LineName::Shaft => "shaft",
        }
    }

    /// The label an analyst reads: `BPFO`, `2×BPFO`, `BPFI−1×`, `2×BSF`, `4×BSF` (the second harmonic of 2 x BSF),
    /// `FTF`, `1×`, `2×`.
    pub fn label(self, harmonic: u32) -> String {
        let times = |base: &str| if harmonic == 1 { base.to_string() } else { format!("{harmonic}×{base}") };
        match self {
            LineName::Bpfo => times("BPFO"),
            LineName::Bpfi => times("BPFI"),
            LineName::BpfiLowerSideband => format!("{}−1×", times("BPFI")),
            LineName::BpfiUpperSideband => format!("{}+1×", times("BPFI")),
            LineName::TwoBsf => format!("{}×BSF", 2 * harmonic),
            LineName::Ftf => times("FTF"),
            LineName::Shaft => format!("{harmonic}×"),
        }
    }

    /// Colour of the line's family (Okabe-Ito, distinguishable with the common colour-vision deficiencies).
    fn colour(self) -> &'static str {
        match self {
            LineName::Bpfo => "#D55E00",
            LineName::Bpfi => "#0072B2",
            LineName::BpfiLowerSideband | LineName::BpfiUpperSideband => "#56B4E9",
            LineName::TwoBsf => "#009E73",
            LineName::Ftf => "#CC79A7",
            LineName::Shaft => "#666666",
        }
    }

    fn dash(self) -> &'static str {
        match self {
            LineName::BpfiLowerSideband | LineName::BpfiUpperSideband => "2 3",
            LineName::Shaft => "1 3",
            _ => "5 3",
        }
    }
}

/// A characteristic line to mark: which line, which harmonic, its order, and how far it stands above its
/// background (peak over median of the neighbourhood), when that was measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Marker {
    line: LineName,
    harmonic: u32,
    order: f64,
    peak_to_background: Option<f64>,
}

impl Marker {
    /// Harmonic 1 or more; order finite and positive.
    pub fn new(line: LineName, harmonic: u32, order: f64) -> Result<Self, PlotError> {
        if harmonic == 0 {
            return Err(PlotError::InvalidParam { field: "marker harmonic", expected: "1 or more", value: 0.0 });
        }
        if !(order.is_finite() && order > 0.0) {
            return Err(PlotError::InvalidParam {
                field: "marker order",
                expected: "a finite positive order",
                value: order,
            });
        }
        Ok(Self { line, harmonic, order, peak_to_background: None })
    }

    /// The measured peak-to-background ratio (finite, positive).
    pub fn with_peak_to_background(mut self, ratio: f64) -> Result<Self, PlotError> {
        if !(ratio.is_finite() && ratio > 0.0) {
            return Err(PlotError::InvalidParam {
                field: "marker peak_to_background",
                expected: "a finite positive ratio",
                value: ratio,
            });
        }
        self.peak_to_background = Some(ratio);
        Ok(self)
    }

    pub fn line(&self) -> LineName {
        self.line
    }

    pub fn harmonic(&self) -> u32 {
        self.harmonic
    }

    pub fn order(&self) -> f64 {
        self.order
    }

    pub fn peak_to_background(&self) -> Option<f64> {
        self.peak_to_background
    }

    /// The order as labelled, two decimals.
    pub fn order_text(&self) -> String {
        format!("{:.2}", self.order)
    }

    /// The ratio as labelled: whole numbers from 10 up, one decimal below.
    pub fn ratio_text(&self) -> Option<String> {
        self.peak_to_background.map(|r| if r >= 9.95 { format!("{r:.0}") } else { format!("{r:.1}") })
    }

    /// The label's second line: the order, and the ratio when measured (`5.42 · 23`, `5.42 · 2.4`).
    pub fn value_text(&self) -> String {
        match self.ratio_text() {
            Some(r) => format!("{} · {r}", self.order_text()),
            None => self.order_text(),
        }
    }
}

/// One class's score in the caption.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    pub label: String,
    /// A probability in [0, 1]; drawn as a bar.
    pub value: f64,
}

/// What is written under the plot: the verdict and scores (when a model answered) and notes (the record, warnings).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Caption {
    pub verdict: Option<String>,
    pub scores: Vec<Score>,
    pub notes: Vec<String>,
}

/// Everything one envelope spectrum figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumFigure {
    /// First line of the title, e.g. the file's name.
    pub title: String,
    /// The demodulation band, e.g. from [`band_description`]; shown under the title.
    pub band: String,
    /// The y axis, e.g. `normalised envelope amplitude`.
    pub amplitude_label: String,
    /// Shaft speed in Hz, written on the order axis so orders read as Hz.
    pub shaft_hz: Option<f64>,
    pub spectrum: Spectrum,
    pub markers: Vec<Marker>,
    pub caption: Caption,
}

/// The demodulation band in words: the whole band up to Nyquist, or the band-pass edges and how they were chosen.
pub fn band_description(band: Option<&crate::dsp::DemodulationBand>, sample_rate_hz: f64) -> String {
    match band {
        None => format!("demodulation band: whole band, 0–{:.0} Hz", sample_rate_hz / 2.0),
        Some(b) => {
            let (lo, hi) = (b.centre_hz - b.bandwidth_hz / 2.0, b.centre_hz + b.bandwidth_hz / 2.0);
            let how = match b.kurtogram {
                Some(k) => format!(" (fast kurtogram: level {}, kurtosis {:.1})", k.level, k.kurtosis),
                None => String::new(),
            };
            format!("demodulation band: {:.0}–{:.0} Hz{how}", lo.max(0.0), hi.min(sample_rate_hz / 2.0))
        }
    }
}

/// Unchecked settings of the spectrum figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumPlotParams {
    /// The highest order drawn; the axis runs from 0 to here.
    pub max_order: f64,
    pub width_px: f64,
    /// Height of the plot area alone; title, labels and caption add to it.
    pub plot_height_px: f64,
}

impl SpectrumPlotParams {
    /// Most markers one figure labels.
    pub const MAX_MARKERS: usize = 200;

    /// 900 px wide with a 240 px plot: with the title, two or three label rows and the caption, about 900 x 470.
    pub fn new(max_order: f64) -> Self {
        Self { max_order, width_px: 900.0, plot_height_px: 240.0 }
    }

    pub fn width_px(mut self, width_px: f64) -> Self {
        self.width_px = width_px;
        self
    }

    pub fn plot_height_px(mut self, plot_height_px: f64) -> Self {
        self.plot_height_px = plot_height_px;
        self
    }

    pub fn check(self) -> Result<SpectrumPlot, PlotError> {
        if !(self.max_order.is_finite() && self.max_order > 0.0 && self.max_order <= 1000.0) {
            return Err(PlotError::InvalidParam {
                field: "max_order",
                expected: "an order in (0, 1000]",
                value: self.max_order,
            });
        }
        if !(320.0..=4000.0).contains(&self.width_px) {
            return Err(PlotError::InvalidParam {
                field: "width_px",
                expected: "between 320 and 4000 px",
                value: self.width_px,
            });
        }
        if !(100.0..=2000.0).contains(&self.plot_height_px) {
            return Err(PlotError::InvalidParam {
                field: "plot_height_px",
                expected: "between 100 and 2000 px",
                value: self.plot_height_px,
            });
        }
        Ok(SpectrumPlot { params: self })
    }
}

/// Checked settings: draws [`SpectrumFigure`]s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpectrumPlot {
    params: SpectrumPlotParams,
}

const MARGIN_LEFT: f64 = 64.0;
const MARGIN_RIGHT: f64 = 18.0;
const TITLE_Y: f64 = 22.0;
const BAND_Y: f64 = 40.0;
const LABELS_TOP: f64 = 52.0;
const LABEL_ROW_PX: f64 = 25.0;
const LABEL_NAME_PX: f64 = 10.0;
const LABEL_VALUE_PX: f64 = 9.5;
/// Rows beyond this share the least crowded row (an overlap, rather than a figure taller than it is wide).
const MAX_LABEL_ROWS: usize = 8;
const TEXT: &str = "#222222";
const MUTED: &str = "#555555";
const GRID: &str = "#e6e6e6";
/// A line this many times above its background stands out clearly (about 1-3 is the noise floor).
pub const STRONG_RATIO: f64 = 10.0;
const STRONG: &str = "#B3261E";

/// Pixel geometry of one figure.
#[derive(Debug, Clone, Copy)]
struct Frame {
    left: f64,
    right: f64,
    top: f64,
    bottom: f64,
    max_order: f64,
    y_lo: f64,
    y_hi: f64,
}

impl Frame {
    fn x(&self, order: f64) -> f64 {
        self.left + order / self.max_order * (self.right - self.left)
    }

    fn y(&self, amplitude: f64) -> f64 {
        self.bottom - (amplitude - self.y_lo) / (self.y_hi - self.y_lo) * (self.bottom - self.top)
    }
}

/// A marker's label and where it goes.
#[derive(Debug, Clone)]
struct PlacedLabel {
    marker: Marker,
    name: String,
    centre_x: f64,
    row: usize,
}

impl SpectrumPlot {
    pub fn params(&self) -> SpectrumPlotParams {
        self.params
    }

    /// The figure as a standalone SVG document. Markers above the highest order are left out.
    pub fn render(&self, figure: &SpectrumFigure) -> Result<String, PlotError> {
        let p = self.params;
        let markers: Vec<Marker> = figure.markers.iter().copied().filter(|m| m.order <= p.max_order).collect();
        if markers.len() > SpectrumPlotParams::MAX_MARKERS {
            return Err(PlotError::TooManyMarkers { markers: markers.len(), max: SpectrumPlotParams::MAX_MARKERS });
        }
        if let Some(index) = figure.caption.scores.iter().position(|s| !s.value.is_finite()) {
            return Err(PlotError::NonFinite {
                what: "caption score",
                index,
                value: figure.caption.scores[index].value,
            });
        }
        let (left, right) = (MARGIN_LEFT, p.width_px - MARGIN_RIGHT);
        let labels = place_labels(&markers, left, right, p.max_order);
        let rows = labels.iter().map(|l| l.row + 1).max().unwrap_or(0);
        let top = LABELS_TOP + rows as f64 * LABEL_ROW_PX + 8.0;
        let bottom = top + p.plot_height_px;
        let (y_lo, y_hi) = amplitude_range(&figure.spectrum, p.max_order);
        let frame = Frame { left, right, top, bottom, max_order: p.max_order, y_lo, y_hi };
        let caption_top = bottom + 52.0;
        let height = caption_top + caption_height(&figure.caption) + 8.0;

        let mut svg =
            Svg::new(p.width_px, height, &format!("Envelope spectrum: {}", figure.title), &describe(figure, &markers));
        header(&mut svg, figure, right);
        axes(&mut svg, &frame, figure);
        svg.open_group("class=\"markers\"");
        for label in &labels {
            marker(&mut svg, &frame, label);
        }
        svg.close_group();
        trace(&mut svg, &frame, &figure.spectrum);
        // The frame over the trace, so a trace at the axis does not hide it.
        svg.rect((left, top), (right - left, bottom - top), "fill=\"none\" stroke=\"#888888\" stroke-width=\"1\"");
        caption(&mut svg, &figure.caption, left, caption_top);
        Ok(svg.finish())
    }
}

/// The `<desc>`: what the picture shows, for a screen reader.
fn describe(figure: &SpectrumFigure, markers: &[Marker]) -> String {
    let mut d = format!("Envelope spectrum in shaft orders; {}.", figure.band);
    if let Some(v) = &figure.caption.verdict {
        d.push_str(&format!(" Verdict: {v}."));
    }
    let shown: Vec<String> =
        markers.iter().map(|m| format!("{} at order {}", m.line.label(m.harmonic), m.value_text())).collect();
    if !shown.is_empty() {
        d.push_str(&format!(" Markers (order · peak/background): {}.", shown.join(", ")));
    }
    d
}

/// Greedy rows: markers left to right, each label in the first row where it clears its left neighbour.
fn place_labels(markers: &[Marker], left: f64, right: f64, max_order: f64) -> Vec<PlacedLabel> {
    let mut sorted: Vec<Marker> = markers.to_vec();
    sorted.sort_by(|a, b| a.order.total_cmp(&b.order).then(a.line.cmp(&b.line)));
    let mut row_ends: Vec<f64> = Vec::new();
    let gap = 4.0;
    sorted
        .into_iter()
        .map(|marker| {
            let name = marker.line.label(marker.harmonic);
            let value = marker.value_text();
            let width = text_width_px(&name, LABEL_NAME_PX).max(text_width_px(&value, LABEL_VALUE_PX));
            let x = left + marker.order / max_order * (right - left);
            let centre_x = x.clamp(left + width / 2.0, right - width / 2.0);
            let (l, r) = (centre_x - width / 2.0, centre_x + width / 2.0);
            let row = match row_ends.iter().position(|&end| end + gap <= l) {
                Some(row) => row,
                None if row_ends.len() < MAX_LABEL_ROWS => {
                    row_ends.push(f64::NEG_INFINITY);
                    row_ends.len() - 1
                }
                None => (0..row_ends.len()).min_by(|&a, &b| row_ends[a].total_cmp(&row_ends[b])).unwrap_or(0),
            };
            row_ends[row] = row_ends[row].max(r);
            PlacedLabel { marker, name, centre_x, row }
        })
        .collect()
}

/// The y range: 0 (or the lowest value) to a little above the highest value drawn, rounded to a tick.
fn amplitude_range(spectrum: &Spectrum, max_order: f64) -> (f64, f64) {
    let drawn = spectrum.orders.iter().zip(&spectrum.amplitude).filter(|(o, _)| **o <= max_order).map(|(_, a)| *a);
    let (lo, hi) = drawn.fold((0.0f64, f64::NEG_INFINITY), |(lo, hi), a| (lo.min(a), hi.max(a)));
    let hi = if hi.is_finite() && hi > lo { hi } else { lo + 1.0 };
    let step = nice_step((hi - lo) / 5.0);
    (lo, lo + ((hi - lo) * 1.04 / step).ceil() * step)
}

/// The tick step nearest `raw` among 1, 2, 2.5 and 5 times a power of ten.
fn nice_step(raw: f64) -> f64 {
    let magnitude = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0].into_iter().map(|m| m * magnitude).find(|&s| s >= raw).unwrap_or(10.0 * magnitude)
}

/// Ticks of `step` from `lo` to `hi`, printed with as many decimals as the step has.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<(f64, String)> {
    let decimals = (0..6).find(|&d| {
        let scaled = step * 10f64.powi(d);
        (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
    });
    let decimals = decimals.unwrap_or(6) as usize;
    #[allow(clippy::cast_possible_truncation, reason = "tick indices of an axis of at most a few thousand orders")]
    let (first, last) = ((lo / step - 1e-9).ceil() as i64, (hi / step + 1e-9).floor() as i64);
    (first..=last).map(|k| k as f64 * step).map(|v| (v, format!("{v:.decimals$}"))).collect()
}

fn header(svg: &mut Svg, figure: &SpectrumFigure, right: f64) {
    svg.text(
        (MARGIN_LEFT, TITLE_Y),
        &format!("Envelope spectrum — {}", figure.title),
        TextStyle::new(15.0, TEXT).bold(),
    );
    svg.text((MARGIN_LEFT, BAND_Y), &figure.band, TextStyle::new(11.5, MUTED));
    svg.text(
        (right, BAND_Y),
        "labels: line, order · peak/background (red from 10)",
        TextStyle::new(11.0, MUTED).anchor(Anchor::End),
    );
}

fn axes(svg: &mut Svg, frame: &Frame, figure: &SpectrumFigure) {
    let width = frame.right - frame.left;
    let px_per_order = width / frame.max_order;
    svg.open_group("class=\"grid\" stroke-width=\"1\"");
    // The shaft's comb: a faint line at every whole order, when they are far enough apart to see.
    if px_per_order >= 6.0 {
        #[allow(clippy::cast_possible_truncation, reason = "the highest order drawn, a few hundred at most")]
        let whole_orders = frame.max_order.floor() as usize;
        for k in 1..=whole_orders {
            let x = frame.x(k as f64);
            svg.line((x, frame.top), (x, frame.bottom), &format!("stroke=\"{GRID}\""));
        }
    }
    let y_step = nice_step((frame.y_hi - frame.y_lo) / 5.0);
    for (value, _) in ticks(frame.y_lo, frame.y_hi, y_step) {
        let y = frame.y(value);
        svg.line((frame.left, y), (frame.right, y), &format!("stroke=\"{GRID}\""));
    }
    svg.close_group();

    let x_step = nice_step(frame.max_order * 48.0 / width).max(if frame.max_order >= 4.0 { 1.0 } else { 0.0 });
    svg.open_group("class=\"x-axis\"");
    for (value, text) in ticks(0.0, frame.max_order, x_step) {
        let x = frame.x(value);
        svg.open_group(&format!("class=\"x-tick\" data-order=\"{text}\""));
        svg.line((x, frame.bottom), (x, frame.bottom + 5.0), "stroke=\"#888888\"");
        svg.text((x, frame.bottom + 18.0), &text, TextStyle::new(11.0, TEXT).anchor(Anchor::Middle));
        svg.close_group();
    }
    let axis = match figure.shaft_hz {
        Some(hz) if hz.is_finite() && hz > 0.0 => format!("shaft order (1× = {hz:.2} Hz)"),
        _ => "shaft order".to_string(),
    };
    let mid = (frame.left + frame.right) / 2.0;
    svg.text((mid, frame.bottom + 36.0), &axis, TextStyle::new(12.0, TEXT).anchor(Anchor::Middle));
    svg.close_group();

    svg.open_group("class=\"y-axis\"");
    for (value, text) in ticks(frame.y_lo, frame.y_hi, y_step) {
        let y = frame.y(value);
        svg.line((frame.left - 5.0, y), (frame.left, y), "stroke=\"#888888\"");
        svg.text((frame.left - 8.0, y + 4.0), &text, TextStyle::new(11.0, TEXT).anchor(Anchor::End));
    }
    let y_mid = (frame.top + frame.bottom) / 2.0;
    svg.open_group(&format!("transform=\"translate({},{}) rotate(-90)\"", px(16.0), px(y_mid)));
    svg.text((0.0, 0.0), &figure.amplitude_label, TextStyle::new(12.0, TEXT).anchor(Anchor::Middle));
    svg.close_group();
    svg.close_group();
}

/// One marker: its line through the plot, its label above, and a dotted leader between them.
fn marker(svg: &mut Svg, frame: &Frame, label: &PlacedLabel) {
    let m = &label.marker;
    let colour = m.line.colour();
    let x = frame.x(m.order);
    svg.open_group(&format!(
        "class=\"marker\" data-line=\"{}\" data-harmonic=\"{}\" data-order=\"{}\"{}",
        m.line.as_str(),
        m.harmonic,
        m.order,
        m.peak_to_background.map(|r| format!(" data-peak-to-background=\"{r}\"")).unwrap_or_default()
    ));
    svg.line(
        (x, frame.top),
        (x, frame.bottom),
        &format!("stroke=\"{colour}\" stroke-width=\"1.3\" stroke-dasharray=\"{}\" opacity=\"0.8\"", m.line.dash()),
    );
    let row_top = frame.top - 8.0 - (label.row + 1) as f64 * LABEL_ROW_PX;
    svg.line(
        (label.centre_x, row_top + LABEL_ROW_PX - 3.0),
        (x, frame.top),
        &format!("stroke=\"{colour}\" stroke-width=\"0.8\" stroke-dasharray=\"1 2\" opacity=\"0.7\""),
    );
    // The name in the family's colour; the order quiet; the ratio bold, and red from STRONG_RATIO up, so the lines
    // that stand out of their background are seen first.
    let order = m.order_text();
    let ratio = m.ratio_text().map(|r| format!("· {r}"));
    let strong = m.peak_to_background.is_some_and(|r| r >= STRONG_RATIO);
    let mut runs = vec![
        TextRun { text: &label.name, fill: None, bold: None, new_line: false, gap_px: 0.0 },
        TextRun { text: &order, fill: Some(MUTED), bold: Some(false), new_line: true, gap_px: 0.0 },
    ];
    if let Some(ratio) = &ratio {
        runs.push(TextRun {
            text: ratio,
            fill: Some(if strong { STRONG } else { TEXT }),
            bold: Some(true),
            new_line: false,
            gap_px: 3.0,
        });
    }
    svg.text_runs(
        (label.centre_x, row_top + LABEL_NAME_PX),
        &runs,
        LABEL_VALUE_PX + 1.5,
        TextStyle::new(LABEL_NAME_PX, colour).anchor(Anchor::Middle).bold(),
    );
    svg.close_group();
}

/// One spectrum point on the page, with its index so a column's kept points stay in order.
#[derive(Debug, Clone, Copy)]
struct TracePoint {
    index: usize,
    x: f64,
    y: f64,
}

/// The points a pixel column keeps: all of them when few, else its first, highest, lowest and last, in order.
fn column_points(bucket: &[TracePoint], points: &mut Vec<(f64, f64)>) {
    if bucket.len() <= 4 {
        points.extend(bucket.iter().map(|p| (p.x, p.y)));
        return;
    }
    let by_y = |a: &&TracePoint, b: &&TracePoint| a.y.total_cmp(&b.y);
    // y grows downwards: the smallest y is the highest amplitude.
    let (highest, lowest) = (bucket.iter().min_by(by_y), bucket.iter().max_by(by_y));
    let mut keep: Vec<TracePoint> =
        [bucket.first(), highest, lowest, bucket.last()].into_iter().flatten().copied().collect();
    keep.sort_by_key(|p| p.index);
    keep.dedup_by_key(|p| p.index);
    points.extend(keep.iter().map(|p| (p.x, p.y)));
}

/// The trace, reduced to each pixel column's first, largest, smallest and last value in the order they occur.
fn trace(svg: &mut Svg, frame: &Frame, spectrum: &Spectrum) {
    let mut points: Vec<(f64, f64)> = Vec::new();
    let mut bucket: Vec<TracePoint> = Vec::new();
    let mut column = i64::MIN;
    for (index, (&order, &amplitude)) in spectrum.orders.iter().zip(&spectrum.amplitude).enumerate() {
        if order > frame.max_order {
            break;
        }
        let point = TracePoint { index, x: frame.x(order), y: frame.y(amplitude) };
        #[allow(clippy::cast_possible_truncation, reason = "a pixel column of a picture a few thousand pixels wide")]
        let col = point.x.floor() as i64;
        if col != column && !bucket.is_empty() {
            column_points(&bucket, &mut points);
            bucket.clear();
        }
        column = col;
        bucket.push(point);
    }
    column_points(&bucket, &mut points);
    svg.polyline(&points, "class=\"trace\" stroke=\"#1a1a1a\" stroke-width=\"1\" stroke-linejoin=\"round\"");
}

fn caption_height(caption: &Caption) -> f64 {
    let verdict = if caption.verdict.is_some() || !caption.scores.is_empty() { 22.0 } else { 0.0 };
    verdict + caption.notes.len() as f64 * 16.0
}

fn caption(svg: &mut Svg, caption: &Caption, left: f64, top: f64) {
    svg.open_group("class=\"caption\"");
    let mut y = top;
    if caption.verdict.is_some() || !caption.scores.is_empty() {
        let mut x = left;
        if let Some(verdict) = &caption.verdict {
            let text = format!("verdict: {verdict}");
            svg.text((x, y + 12.0), &text, TextStyle::new(14.0, TEXT).bold());
            x += text_width_px(&text, 14.0) + 20.0;
        }
        let best = caption.scores.iter().map(|s| s.value).fold(f64::NEG_INFINITY, f64::max);
        for score in &caption.scores {
            let text = format!("{} {:.3}", score.label, score.value);
            let style = TextStyle::new(12.0, TEXT);
            svg.text((x, y + 12.0), &text, if score.value == best { style.bold() } else { style });
            x += text_width_px(&text, 12.0) + 2.0;
            let bar = 40.0 * score.value.clamp(0.0, 1.0);
            svg.rect((x, y + 4.0), (40.0, 8.0), "fill=\"#eeeeee\"");
            svg.rect((x, y + 4.0), (bar, 8.0), "fill=\"#444444\"");
            x += 56.0;
        }
        y += 22.0;
    }
    for note in &caption.notes {
        svg.text((left, y + 11.0), note, TextStyle::new(11.0, MUTED));
        y += 16.0;
    }
    svg.close_group();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spectra_are_refused_with_the_reason() {
        assert_eq!(
            Spectrum::new(vec![0.0], vec![1.0, 2.0]),
            Err(PlotError::LengthMismatch { orders: 1, amplitudes: 2 })
        );
        assert_eq!(Spectrum::new(vec![0.0], vec![1.0]), Err(PlotError::TooFewPoints { points: 1 }));
        assert!(matches!(
            Spectrum::new(vec![0.0, f64::NAN], vec![1.0, 2.0]),
            Err(PlotError::NonFinite { what: "spectrum order", index: 1, .. })
        ));
        assert_eq!(
            Spectrum::new(vec![0.0, 1.0, 1.0], vec![1.0, 2.0, 3.0]),
            Err(PlotError::OrdersNotIncreasing { index: 2, value: 1.0 })
        );
        assert!(Spectrum::uniform(0.0, vec![1.0, 2.0]).is_err());
        assert!(Marker::new(LineName::Bpfo, 0, 3.5).is_err());
        assert!(Marker::new(LineName::Bpfo, 1, -3.5).is_err());
        assert!(Marker::new(LineName::Bpfo, 1, 3.5).unwrap().with_peak_to_background(f64::INFINITY).is_err());
        assert!(SpectrumPlotParams::new(0.0).check().is_err());
        assert!(SpectrumPlotParams::new(10.0).width_px(100.0).check().is_err());
    }

    #[test]
    fn labels_name_the_line_and_its_harmonic() {
        assert_eq!(LineName::Bpfo.label(1), "BPFO");
        assert_eq!(LineName::Bpfi.label(2), "2×BPFI");
        assert_eq!(LineName::BpfiUpperSideband.label(1), "BPFI+1×");
        assert_eq!(LineName::BpfiLowerSideband.label(3), "3×BPFI−1×");
        assert_eq!(LineName::TwoBsf.label(1), "2×BSF");
        assert_eq!(LineName::TwoBsf.label(2), "4×BSF");
        assert_eq!(LineName::Shaft.label(2), "2×");
        let m = Marker::new(LineName::Bpfi, 1, 5.4152).unwrap();
        assert_eq!(m.value_text(), "5.42");
        assert_eq!(m.with_peak_to_background(23.4).unwrap().value_text(), "5.42 · 23");
        assert_eq!(m.with_peak_to_background(2.44).unwrap().value_text(), "5.42 · 2.4");
    }

    fn label_width(l: &PlacedLabel) -> f64 {
        text_width_px(&l.name, LABEL_NAME_PX).max(text_width_px(&l.marker.value_text(), LABEL_VALUE_PX))
    }

    /// Labels that would overlap go to another row, labels far apart share one, no two labels in a row overlap,
    /// and every label stays inside the plot's width.
    #[test]
    fn label_rows_never_overlap() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..100 {
            let n = rng.random_range(1..25);
            let markers: Vec<Marker> = (0..n)
                .map(|_| Marker::new(LineName::Bpfi, rng.random_range(1..4), rng.random_range(0.1..25.0)).unwrap())
                .collect();
            let placed = place_labels(&markers, 64.0, 882.0, 25.0);
            assert_eq!(placed.len(), markers.len());
            assert!(placed.iter().all(|l| l.row < MAX_LABEL_ROWS - 1), "this test stays below the row limit");
            for a in &placed {
                let wa = label_width(a);
                assert!(a.centre_x - wa / 2.0 >= 64.0 - 1e-9 && a.centre_x + wa / 2.0 <= 882.0 + 1e-9);
                for b in placed.iter().filter(|b| b.row == a.row && !std::ptr::eq(*b, a)) {
                    assert!((a.centre_x - b.centre_x).abs() >= (wa + label_width(b)) / 2.0, "{a:?} {b:?}");
                }
            }
        }
        let far = [Marker::new(LineName::Bpfo, 1, 2.0).unwrap(), Marker::new(LineName::Bpfo, 2, 20.0).unwrap()];
        assert!(place_labels(&far, 64.0, 882.0, 25.0).iter().all(|l| l.row == 0));
        let near = [Marker::new(LineName::Bpfo, 3, 10.75).unwrap(), Marker::new(LineName::Bpfi, 2, 10.83).unwrap()];
        let rows: Vec<usize> = place_labels(&near, 64.0, 882.0, 25.0).iter().map(|l| l.row).collect();
        assert_eq!(rows, [0, 1]);
    }

    /// A crowd of labels at one order fills the rows and then shares them: every label is placed, within the limit.
    #[test]
    fn a_crowd_of_labels_stays_within_the_row_limit() {
        let crowd: Vec<Marker> =
            (0..40).map(|k| Marker::new(LineName::Bpfo, 1, 5.0 + k as f64 * 1e-3).unwrap()).collect();
        let placed = place_labels(&crowd, 64.0, 882.0, 25.0);
        assert_eq!(placed.len(), 40);
        assert_eq!(placed.iter().map(|l| l.row).max(), Some(MAX_LABEL_ROWS - 1));
    }

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(nice_step(0.17), 0.2);
        assert_eq!(nice_step(2.3), 2.5);
        assert_eq!(nice_step(7.0), 10.0);
        let t: Vec<String> = ticks(0.0, 1.0, 0.25).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["0.00", "0.25", "0.50", "0.75", "1.00"]);
        let t: Vec<String> = ticks(0.0, 0.6, 0.2).into_iter().map(|t| t.1).collect();
        assert_eq!(t, ["0.0", "0.2", "0.4", "0.6"]);
        let t: Vec<String> = ticks(0.0, 18.4, 2.0).into_iter().map(|t| t.1).collect();
        assert_eq!(t.last().map(String::as_str), Some("18"));
    }
}
