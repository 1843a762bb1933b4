//! A minimal SVG writer: escaped text, compact numbers, and the handful of elements the figures use.
//!
//! Every attribute value and text node goes through [`escape`], so a file name or a label with `<`, `&` or quotes
//! still gives well-formed XML. Presentation attributes are used instead of a `<style>` sheet, so an SVG inlined
//! into an HTML page cannot restyle the page around it.

use std::fmt::Write as _;

/// Font stack of every figure: fonts a viewer already has; nothing is fetched.
pub const FONT_FAMILY: &str = "DejaVu Sans, Verdana, Arial, sans-serif";

/// Text with the five XML special characters replaced by their entities, control characters (not allowed in XML
/// 1.0) dropped.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => {}
            c => out.push(c),
        }
    }
    out
}

/// A coordinate with one decimal (a tenth of a pixel is below what any screen shows), without a trailing `.0`.
pub fn px(value: f64) -> String {
    let rounded = (value * 10.0).round() / 10.0;
    // -0.0 prints as "-0".
    let rounded = if rounded == 0.0 { 0.0 } else { rounded };
    if rounded.fract() == 0.0 {
        format!("{rounded:.0}")
    } else {
        format!("{rounded:.1}")
    }
}

/// Horizontal anchor of a text element.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn as_str(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

/// Style of a text element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextStyle<'a> {
    pub size_px: f64,
    pub fill: &'a str,
    pub anchor: Anchor,
    pub bold: bool,
}

impl<'a> TextStyle<'a> {
    pub fn new(size_px: f64, fill: &'a str) -> Self {
        Self { size_px, fill, anchor: Anchor::Start, bold: false }
    }

    pub fn anchor(mut self, anchor: Anchor) -> Self {
        self.anchor = anchor;
        self
    }

    pub fn bold(mut self) -> Self {
        self.bold = true;
        self
    }

    fn attributes(&self) -> String {
        let mut a = format!("font-size=\"{}\" fill=\"{}\"", px(self.size_px), escape(self.fill));
        if self.anchor != Anchor::Start {
            let _ = write!(a, " text-anchor=\"{}\"", self.anchor.as_str());
        }
        if self.bold {
            a.push_str(" font-weight=\"bold\"");
        }
        a
    }
}

/// A piece of a text element: see [`Svg::text_runs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextRun<'a> {
    pub text: &'a str,
    pub fill: Option<&'a str>,
    pub bold: Option<bool>,
    pub new_line: bool,
    /// A gap before the run, px: spaces at a run's edge are collapsed away by some renderers.
    pub gap_px: f64,
}

/// Width a text takes in the figures' font, estimated from its length: DejaVu Sans, the widest font of the stack,
/// averages about 0.6 em a character for this mix of capitals, digits and signs.
pub fn text_width_px(text: &str, size_px: f64) -> f64 {
    text.chars().count() as f64 * 0.6 * size_px
}

/// An SVG document being written.
#[derive(Debug)]
pub struct Svg {
    out: String,
}

impl Svg {
    /// Opens the root element with its size, an accessible title and a description.
    pub fn new(width_px: f64, height_px: f64, title: &str, description: &str) -> Self {
        let mut out = String::with_capacity(32 * 1024);
        let (w, h) = (px(width_px), px(height_px));
        let _ = write!(
            out,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" \
             height=\"{h}\" viewBox=\"0 0 {w} {h}\" role=\"img\" font-family=\"{FONT_FAMILY}\">\n<title>{}</title>\n\
             <desc>{}</desc>\n<rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
            escape(title),
            escape(description)
        );
        Self { out }
    }

    /// Opens a group with raw attributes (the caller escapes values it did not make itself).
    pub fn open_group(&mut self, attributes: &str) {
        if attributes.is_empty() {
            self.out.push_str("<g>\n");
        } else {
            let _ = writeln!(self.out, "<g {attributes}>");
        }
    }

    pub fn close_group(&mut self) {
        self.out.push_str("</g>\n");
    }

    pub fn line(&mut self, (x1, y1): (f64, f64), (x2, y2): (f64, f64), attributes: &str) {
        let _ = writeln!(
            self.out,
            "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\"{}{attributes}/>",
            px(x1),
            px(y1),
            px(x2),
            px(y2),
            if attributes.is_empty() { "" } else { " " }
        );
    }

    pub fn rect(&mut self, (x, y): (f64, f64), (width, height): (f64, f64), attributes: &str) {
        let _ = writeln!(
            self.out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" {attributes}/>",
            px(x),
            px(y),
            px(width.max(0.0)),
            px(height.max(0.0))
        );
    }

    pub fn polyline(&mut self, points: &[(f64, f64)], attributes: &str) {
        self.out.push_str("<polyline points=\"");
        for (i, &(x, y)) in points.iter().enumerate() {
            if i > 0 {
                self.out.push(' ');
            }
            let _ = write!(self.out, "{},{}", px(x), px(y));
        }
        let _ = writeln!(self.out, "\" fill=\"none\" {attributes}/>");
    }

    /// One text element; `text` is escaped here.
    pub fn text(&mut self, (x, y): (f64, f64), text: &str, style: TextStyle<'_>) {
        let _ =
            writeln!(self.out, "<text x=\"{}\" y=\"{}\" {}>{}</text>", px(x), px(y), style.attributes(), escape(text));
    }

    /// One text element made of runs: a run that starts a line goes `line_height_px` below the last line, at `x`;
    /// the others continue the line. Each run may set its own fill and weight over the element's `style`.
    pub fn text_runs(&mut self, (x, y): (f64, f64), runs: &[TextRun<'_>], line_height_px: f64, style: TextStyle<'_>) {
        let _ = write!(self.out, "<text x=\"{}\" y=\"{}\" {}>", px(x), px(y), style.attributes());
        for (i, run) in runs.iter().enumerate() {
            let mut attributes = String::new();
            if i > 0 && run.new_line {
                let _ = write!(attributes, " x=\"{}\" dy=\"{}\"", px(x), px(line_height_px));
            }
            if run.gap_px != 0.0 {
                let _ = write!(attributes, " dx=\"{}\"", px(run.gap_px));
            }
            if let Some(fill) = run.fill {
                let _ = write!(attributes, " fill=\"{}\"", escape(fill));
            }
            if let Some(bold) = run.bold {
                attributes.push_str(if bold { " font-weight=\"bold\"" } else { " font-weight=\"normal\"" });
            }
            let _ = write!(self.out, "<tspan{attributes}>{}</tspan>", escape(run.text));
        }
        self.out.push_str("</text>\n");
    }

    /// Closes the root element and returns the document.
    pub fn finish(mut self) -> String {
        self.out.push_str("</svg>\n");
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_leaves_no_markup_and_no_control_characters() {
        assert_eq!(escape("a<b>&\"c'"), "a&lt;b&gt;&amp;&quot;c&apos;");
        assert_eq!(escape("x\u{1}y\tz"), "xy z");
        assert_eq!(escape("BPFI−1× · 5.42"), "BPFI−1× · 5.42");
    }

    #[test]
    fn coordinates_have_at_most_one_decimal() {
        assert_eq!(px(12.0), "12");
        assert_eq!(px(12.04), "12");
        assert_eq!(px(12.06), "12.1");
        assert_eq!(px(-0.01), "0");
        assert_eq!(px(-3.25), "-3.3");
    }
}
