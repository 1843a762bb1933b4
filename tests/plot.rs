//! The SVG pictures: well-formed XML, a labelled marker per line at the right place, the ratios the line encoder
//! reads, and a golden picture of one CWRU cut drawn by `spall envelope --plot`.
//!
//! The golden is rewritten on purpose only: `SPALL_UPDATE_GOLDEN=1 cargo test --test plot` (it rewrites
//! `tests/fixtures/plot/ir007_0_105_0s_2s.svg` and its copy `docs/envelope-ir007.svg`); review the picture.

use std::path::Path;
use std::process::Command;

use spall::bearing::BearingGeometry;
use spall::diagnosis::{EVIDENCE_BACKGROUND_ORDERS, EVIDENCE_TOLERANCE};
use spall::domain::{SampleRate, ShaftSpeed};
use spall::dsp::{envelope_spectrum, BandSelection};
use spall::features::LineParams;
use spall::plot::{
    bearing_markers, Caption, ConfusionFigure, LineName, Marker, Score, Spectrum, SpectrumFigure, SpectrumPlotParams,
};

const RECORD: &str = "tests/fixtures/answers/ir007_0_105_0s_2s.npy";
const GOLDEN: &str = "tests/fixtures/plot/ir007_0_105_0s_2s.svg";
const DOCS_COPY: &str = "docs/envelope-ir007.svg";

/// One marker as the SVG carries it.
#[derive(Debug, Clone)]
struct DrawnMarker {
    line: String,
    harmonic: u32,
    order: f64,
    ratio: Option<f64>,
    x: f64,
    texts: Vec<String>,
}

/// The order axis: x of each labelled tick, fitted by least squares to `x = a + b order`.
fn axis(doc: &roxmltree::Document<'_>) -> (f64, f64) {
    let ticks: Vec<(f64, f64)> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("x-tick"))
        .map(|g| {
            let order: f64 = g.attribute("data-order").unwrap().parse().unwrap();
            let line = g.children().find(|c| c.has_tag_name("line")).unwrap();
            (order, line.attribute("x1").unwrap().parse().unwrap())
        })
        .collect();
    assert!(ticks.len() >= 3, "{ticks:?}");
    let n = ticks.len() as f64;
    let (mo, mx) = (ticks.iter().map(|t| t.0).sum::<f64>() / n, ticks.iter().map(|t| t.1).sum::<f64>() / n);
    let b = ticks.iter().map(|t| (t.0 - mo) * (t.1 - mx)).sum::<f64>()
        / ticks.iter().map(|t| (t.0 - mo).powi(2)).sum::<f64>();
    (mx - b * mo, b)
}

fn drawn_markers(doc: &roxmltree::Document<'_>) -> Vec<DrawnMarker> {
    doc.descendants()
        .filter(|n| n.attribute("class") == Some("marker"))
        .map(|g| {
            let line = g.children().find(|c| c.has_tag_name("line")).expect("a marker line");
            let x1: f64 = line.attribute("x1").unwrap().parse().unwrap();
            assert_eq!(line.attribute("x1"), line.attribute("x2"), "marker lines are vertical");
            DrawnMarker {
                line: g.attribute("data-line").unwrap().to_string(),
                harmonic: g.attribute("data-harmonic").unwrap().parse().unwrap(),
                order: g.attribute("data-order").unwrap().parse().unwrap(),
                ratio: g.attribute("data-peak-to-background").map(|r| r.parse().unwrap()),
                x: x1,
                texts: g
                    .descendants()
                    .filter(|t| t.has_tag_name("text"))
                    .map(|t| t.descendants().filter(|d| d.is_text()).filter_map(|d| d.text()).collect::<String>())
                    .collect(),
            }
        })
        .collect()
}

/// Every marker's x maps back to its order through the axis (within 0.11 px: the marker's and the ticks'
/// coordinates are each rounded to 0.1 px), and it carries a text giving its line and its order.
fn check_markers(doc: &roxmltree::Document<'_>, expected: &[Marker]) -> Vec<DrawnMarker> {
    let (a, b) = axis(doc);
    let drawn = drawn_markers(doc);
    assert_eq!(drawn.len(), expected.len(), "{drawn:?}");
    for m in expected {
        let d = drawn
            .iter()
            .find(|d| d.line == m.line().as_str() && d.harmonic == m.harmonic())
            .unwrap_or_else(|| panic!("no marker for {m:?}"));
        assert!((d.order - m.order()).abs() < 1e-12, "{d:?} {m:?}");
        let order_at_x = (d.x - a) / b;
        assert!((order_at_x - m.order()).abs() <= 0.11 / b, "{m:?} drawn at x {} = order {order_at_x}", d.x);
        let order_text = format!("{:.2}", m.order());
        assert!(d.texts.iter().any(|t| t.contains(&order_text)), "{m:?}: {:?}", d.texts);
        assert!(d.texts.iter().any(|t| t.contains(&m.line().label(m.harmonic()))), "{m:?}: {:?}", d.texts);
    }
    drawn
}

fn synthetic_figure(title: &str) -> (SpectrumFigure, Vec<Marker>) {
    let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
    let step = 0.0167;
    let amplitude: Vec<f64> =
        (0..1500).map(|i| ((i as f64 * 0.37).sin().abs() * 0.2 + 0.01) * if i == 324 { 5.0 } else { 1.0 }).collect();
    let markers: Vec<Marker> = bearing_markers(&orders, 3, true, 18.0)
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(i, m)| if i % 2 == 0 { m.with_peak_to_background(1.0 + i as f64).unwrap() } else { m })
        .collect();
    let figure = SpectrumFigure {
        title: title.to_string(),
        band: "demodulation band: whole band, 0–6000 Hz".to_string(),
        amplitude_label: "normalised envelope amplitude".to_string(),
        shaft_hz: Some(29.95),
        spectrum: Spectrum::uniform(step, amplitude).unwrap(),
        markers: markers.clone(),
        caption: Caption {
            verdict: Some("inner_race".into()),
            scores: vec![
                Score { label: "healthy".into(), value: 0.1 },
                Score { label: "inner_race".into(), value: 0.9 },
            ],
            notes: vec!["a note with <markup> & \"quotes\"".into()],
        },
    };
    (figure, markers)
}

#[test]
fn the_spectrum_svg_is_xml_with_a_labelled_marker_at_each_line() {
    let title = "record <1> & 'two' \"three\"";
    let (figure, markers) = synthetic_figure(title);
    let svg = SpectrumPlotParams::new(18.0).check().unwrap().render(&figure).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(root.tag_name().namespace(), Some("http://www.w3.org/2000/svg"));
    let width: f64 = root.attribute("width").unwrap().parse().unwrap();
    let height: f64 = root.attribute("height").unwrap().parse().unwrap();
    assert_eq!(width, 900.0);
    assert!((380.0..=560.0).contains(&height), "height {height}");
    let texts: String = doc.descendants().filter(|n| n.is_text()).filter_map(|n| n.text()).collect();
    assert!(texts.contains(title), "the title survives escaping");
    assert!(texts.contains("a note with <markup> & \"quotes\""));
    assert!(texts.contains("verdict: inner_race") && texts.contains("inner_race 0.900"));
    assert!(!svg.contains("<script") && !svg.contains("href"), "nothing active, nothing outside");
    let drawn = check_markers(&doc, &markers);
    for m in &markers {
        let d = drawn.iter().find(|d| d.line == m.line().as_str() && d.harmonic == m.harmonic()).unwrap();
        match m.peak_to_background() {
            Some(r) => assert!(d.ratio.is_some_and(|x| (x - r).abs() < 1e-12), "{d:?}"),
            None => assert!(d.ratio.is_none(), "{d:?}"),
        }
    }
    let polyline = doc.descendants().find(|n| n.attribute("class") == Some("trace")).unwrap();
    let points = polyline.attribute("points").unwrap().split(' ').count();
    assert!(points > 100 && points <= 4 * 820, "{points} points");
}

/// Markers past the highest order are left out; a spectrum longer than the axis is cut at it.
#[test]
fn markers_and_trace_stop_at_the_highest_order() {
    let (mut figure, _) = synthetic_figure("cut");
    figure.markers.push(Marker::new(LineName::Bpfo, 9, 32.26).unwrap());
    let svg = SpectrumPlotParams::new(10.0).check().unwrap().render(&figure).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let (a, b) = axis(&doc);
    let drawn = drawn_markers(&doc);
    assert!(!drawn.is_empty() && drawn.iter().all(|d| d.order <= 10.0), "{drawn:?}");
    let polyline = doc.descendants().find(|n| n.attribute("class") == Some("trace")).unwrap();
    let last_x: f64 = polyline
        .attribute("points")
        .unwrap()
        .split(' ')
        .next_back()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((last_x - a) / b <= 10.0 + 0.1 / b, "the trace ends at order {}", (last_x - a) / b);
}

#[test]
fn the_confusion_matrix_carries_counts_and_row_percentages() {
    let classes: Vec<String> = ["healthy", "outer_race", "inner_race"].iter().map(|s| s.to_string()).collect();
    let counts = vec![vec![38, 2, 0], vec![4, 35, 1], vec![0, 0, 40]];
    let figure = ConfusionFigure::new("evaluate <cwru>", "accuracy 94.2 %", classes.clone(), counts.clone()).unwrap();
    let svg = figure.render();
    let doc = roxmltree::Document::parse(&svg).expect("well-formed");
    let cells: Vec<roxmltree::Node<'_, '_>> =
        doc.descendants().filter(|n| n.attribute("class") == Some("cell")).collect();
    assert_eq!(cells.len(), 9);
    for cell in cells {
        let t = classes.iter().position(|c| Some(c.as_str()) == cell.attribute("data-true")).unwrap();
        let p = classes.iter().position(|c| Some(c.as_str()) == cell.attribute("data-predicted")).unwrap();
        let texts: Vec<&str> = cell
            .descendants()
            .filter(|n| n.is_text())
            .filter_map(|n| n.text())
            .filter(|t| !t.trim().is_empty())
            .collect();
        let row: u64 = counts[t].iter().sum();
        assert_eq!(texts[0], counts[t][p].to_string());
        assert_eq!(texts[1], format!("{:.1} %", 100.0 * counts[t][p] as f64 / row as f64));
    }
    let all: String = doc.descendants().filter(|n| n.is_text()).filter_map(|n| n.text()).collect();
    assert!(all.contains("evaluate <cwru>") && all.contains("predicted") && all.contains("true"));
}

/// Numbers may differ in their last printed digit (floating point in the FFT); everything else must be equal.
fn same_picture(got: &str, want: &str) -> Result<(), String> {
    fn tokens(s: &str) -> Vec<(bool, &str)> {
        let bytes = s.as_bytes();
        let mut out = Vec::new();
        let mut i = 0;
        while i < bytes.len() {
            let start = i;
            let number_start =
                bytes[i].is_ascii_digit() || (bytes[i] == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
            if number_start {
                i += 1;
                while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.' || bytes[i] == b'e') {
                    i += 1;
                }
            } else {
                while i < bytes.len() && !bytes[i].is_ascii_digit() && bytes[i] != b'-' {
                    i += 1;
                }
                if i == start {
                    i += 1;
                }
            }
            out.push((number_start, &s[start..i]));
        }
        out
    }
    let (g, w) = (tokens(got), tokens(want));
    if g.len() != w.len() {
        return Err(format!("{} tokens, the golden has {}", g.len(), w.len()));
    }
    for (k, ((gn, gt), (_, wt))) in g.iter().zip(&w).enumerate() {
        if gt == wt {
            continue;
        }
        let numbers = (*gn).then(|| (gt.parse::<f64>(), wt.parse::<f64>()));
        let Some((Ok(a), Ok(b))) = numbers else {
            return Err(format!("token {k}: '{gt}' where the golden has '{wt}'"));
        };
        let decimals = wt.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
        let tolerance = (1.01 * 10f64.powi(-decimals)).max(1e-9 * b.abs());
        if (a - b).abs() > tolerance {
            return Err(format!("token {k}: {gt} where the golden has {wt}"));
        }
    }
    Ok(())
}

fn envelope_plot(out: &Path) {
    let output = Command::new(env!("CARGO_BIN_EXE_spall"))
        .args(["envelope", RECORD, "--sample-rate-hz", "12000", "--rpm", "1797", "--geometry", "6205-cwru-de"])
        .arg("--plot")
        .arg(out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(output.stdout.is_empty(), "with --plot and no --out, nothing on stdout");
}

/// `spall envelope --plot` on the shipped answers' inner race cut: the golden picture, its markers at the bearing's
/// orders, and each ratio the one the line encoder reads on the record's envelope spectrum (computed here).
#[test]
fn spall_envelope_draws_the_golden_picture_of_a_cwru_cut() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ir007.svg");
    envelope_plot(&out);
    let svg = std::fs::read_to_string(&out).unwrap();
    if std::env::var_os("SPALL_UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(Path::new(GOLDEN).parent().unwrap()).unwrap();
        std::fs::write(GOLDEN, &svg).unwrap();
        std::fs::write(DOCS_COPY, &svg).unwrap();
    }
    let golden = std::fs::read_to_string(GOLDEN).expect("the golden SVG (SPALL_UPDATE_GOLDEN=1 writes it)");
    if let Err(difference) = same_picture(&svg, &golden) {
        panic!("the picture differs from {GOLDEN}: {difference}; if on purpose, SPALL_UPDATE_GOLDEN=1");
    }
    assert_eq!(std::fs::read_to_string(DOCS_COPY).unwrap(), golden, "{DOCS_COPY} is the golden's copy");

    let doc = roxmltree::Document::parse(&svg).unwrap();
    let orders = BearingGeometry::preset("6205-cwru-de").unwrap().characteristic_orders();
    let samples = spall::formats::read_recording(Path::new(RECORD), &Default::default()).unwrap().samples;
    let spectrum = envelope_spectrum(
        &samples,
        SampleRate::new(12_000.0).unwrap(),
        ShaftSpeed::from_rpm(1797.0).unwrap(),
        &BandSelection::WholeBand,
    )
    .unwrap();
    let encoder = LineParams::new(orders, 3, EVIDENCE_TOLERANCE, EVIDENCE_BACKGROUND_ORDERS).check().unwrap();
    let max_order = encoder.highest_order(spectrum.order_step()).unwrap().ceil();
    let expected = bearing_markers(&orders, 3, true, max_order).unwrap();
    let drawn = check_markers(&doc, &expected);
    let encoded = encoder.encode_normalised(&spectrum.normalised, spectrum.order_step()).unwrap();
    for (centre, ln_ratio) in encoded.centre_orders.iter().zip(&encoded.features) {
        let d =
            drawn.iter().find(|d| (d.order - centre).abs() < 1e-9).unwrap_or_else(|| panic!("no marker at {centre}"));
        let ratio = d.ratio.unwrap_or_else(|| panic!("{d:?} has no ratio"));
        assert!((ratio / ln_ratio.exp() - 1.0).abs() < 1e-9, "{d:?}: the encoder reads {}", ln_ratio.exp());
    }
    // An inner race fault: BPFI stands far above its background, the outer race line does not.
    let ratio =
        |line: &str, h: u32| drawn.iter().find(|d| d.line == line && d.harmonic == h).and_then(|d| d.ratio).unwrap();
    assert!(ratio("bpfi", 1) > 10.0 && ratio("bpfo", 1) < 5.0, "bpfi {} bpfo {}", ratio("bpfi", 1), ratio("bpfo", 1));
}

/// The golden comparison itself: a changed label or a number beyond its last digit is a difference.
#[test]
fn the_golden_comparison_tolerates_only_the_last_digit() {
    assert!(same_picture("<a x=\"12.3\">BPFI 5.42</a>", "<a x=\"12.4\">BPFI 5.42</a>").is_ok());
    assert!(same_picture("<a x=\"12.1\">BPFI</a>", "<a x=\"12.4\">BPFI</a>").is_err());
    assert!(same_picture("<a>BPFO</a>", "<a>BPFI</a>").is_err());
    assert!(same_picture("<a>1 2</a>", "<a>1 2 3</a>").is_err());
}

/// Bad picture settings are refused with the flag and the reason, and no picture is left behind.
#[test]
fn spall_envelope_refuses_bad_picture_settings_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bad.svg");
    for (flags, expected) in [
        (vec!["--geometry", "6205-cwru-de", "--max-order", "0"], "max_order must be an order in (0, 1000], got 0"),
        (vec!["--geometry", "9,7.94"], "--geometry"),
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_spall"))
            .args(["envelope", RECORD, "--sample-rate-hz", "12000", "--rpm", "1797"])
            .args(&flags)
            .arg("--plot")
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{flags:?}");
        assert!(stderr.contains(expected), "{flags:?}: {stderr}");
        assert!(!out.exists(), "{flags:?} left a picture");
    }
}
