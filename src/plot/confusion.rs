//! A confusion matrix as an SVG figure: rows are the true classes, columns the predicted ones; each cell shows its
//! count and its share of the row (the class's recall on the diagonal), shaded by that share: blue on the diagonal,
//! orange off it, so the errors stand out whatever their count.

use super::svg::{text_width_px, Anchor, Svg, TextStyle};
use super::PlotError;

/// A checked confusion matrix with its titles.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfusionFigure {
    title: String,
    subtitle: String,
    classes: Vec<String>,
    counts: Vec<Vec<u64>>,
}

const CELL_W: f64 = 112.0;
const CELL_H: f64 = 58.0;
const TEXT: &str = "#222222";
const MUTED: &str = "#555555";

impl ConfusionFigure {
    /// Most classes one figure draws.
    pub const MAX_CLASSES: usize = 16;

    /// `counts[t][p]`: samples of true class `t` predicted as `p`, both in `classes` order.
    pub fn new(
        title: impl Into<String>,
        subtitle: impl Into<String>,
        classes: Vec<String>,
        counts: Vec<Vec<u64>>,
    ) -> Result<Self, PlotError> {
        let n = classes.len();
        if n == 0 || n > Self::MAX_CLASSES {
            return Err(PlotError::ClassCount { classes: n, max: Self::MAX_CLASSES });
        }
        if counts.len() != n {
            return Err(PlotError::RowCount { classes: n, rows: counts.len() });
        }
        if let Some((row, r)) = counts.iter().enumerate().find(|(_, r)| r.len() != n) {
            return Err(PlotError::ColumnCount { row, columns: r.len(), classes: n });
        }
        Ok(Self { title: title.into(), subtitle: subtitle.into(), classes, counts })
    }

    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    pub fn counts(&self) -> &[Vec<u64>] {
        &self.counts
    }

    /// The figure as a standalone SVG document.
    pub fn render(&self) -> String {
        let n = self.classes.len();
        let label_w = self.classes.iter().map(|c| text_width_px(c, 12.0)).fold(60.0, f64::max) + 44.0;
        let (left, top) = (label_w, 86.0);
        let width = (left + n as f64 * CELL_W + 90.0).max(text_width_px(&self.title, 15.0) + 40.0);
        let height = top + n as f64 * CELL_H + 40.0;
        let description = format!(
            "Confusion matrix of {} classes ({}), rows true, columns predicted; {}",
            n,
            self.classes.join(", "),
            self.subtitle
        );
        let mut svg = Svg::new(width, height, &format!("Confusion matrix: {}", self.title), &description);
        svg.text((20.0, 24.0), &self.title, TextStyle::new(15.0, TEXT).bold());
        svg.text((20.0, 42.0), &self.subtitle, TextStyle::new(11.5, MUTED));
        let grid_mid_x = left + n as f64 * CELL_W / 2.0;
        svg.text((grid_mid_x, 64.0), "predicted", TextStyle::new(12.0, TEXT).anchor(Anchor::Middle).bold());
        for (j, class) in self.classes.iter().enumerate() {
            let x = left + (j as f64 + 0.5) * CELL_W;
            svg.text((x, top - 8.0), class, TextStyle::new(12.0, TEXT).anchor(Anchor::Middle));
        }
        svg.text(
            (left + n as f64 * CELL_W + 45.0, top - 8.0),
            "samples",
            TextStyle::new(12.0, MUTED).anchor(Anchor::Middle),
        );
        let grid_mid_y = top + n as f64 * CELL_H / 2.0;
        svg.open_group(&format!("transform=\"translate(18,{}) rotate(-90)\"", super::svg::px(grid_mid_y)));
        svg.text((0.0, 0.0), "true", TextStyle::new(12.0, TEXT).anchor(Anchor::Middle).bold());
        svg.close_group();
        for (i, row) in self.counts.iter().enumerate() {
            let y = top + i as f64 * CELL_H;
            svg.text(
                (left - 10.0, y + CELL_H / 2.0 + 4.0),
                &self.classes[i],
                TextStyle::new(12.0, TEXT).anchor(Anchor::End),
            );
            let total: u64 = row.iter().sum();
            for (j, &count) in row.iter().enumerate() {
                self.cell(&mut svg, (left + j as f64 * CELL_W, y), (i, j), count, total);
            }
            svg.text(
                (left + n as f64 * CELL_W + 45.0, y + CELL_H / 2.0 + 4.0),
                &total.to_string(),
                TextStyle::new(12.0, MUTED).anchor(Anchor::Middle),
            );
        }
        svg.finish()
    }

    fn cell(&self, svg: &mut Svg, (x, y): (f64, f64), (i, j): (usize, usize), count: u64, total: u64) {
        let share = if total > 0 { count as f64 / total as f64 } else { 0.0 };
        let colour = if i == j { "#0072B2" } else { "#D55E00" };
        svg.open_group(&format!(
            "class=\"cell\" data-true=\"{}\" data-predicted=\"{}\" data-count=\"{count}\"",
            super::svg::escape(&self.classes[i]),
            super::svg::escape(&self.classes[j])
        ));
        svg.rect((x, y), (CELL_W, CELL_H), "fill=\"#ffffff\" stroke=\"#cccccc\"");
        if count > 0 {
            // At least a tint for any count, so one error in a thousand is still seen.
            let opacity = 0.08 + 0.8 * share;
            svg.rect(
                (x + 1.0, y + 1.0),
                (CELL_W - 2.0, CELL_H - 2.0),
                &format!("fill=\"{colour}\" fill-opacity=\"{opacity:.3}\""),
            );
        }
        let ink = if share > 0.55 { "#ffffff" } else { TEXT };
        let percent = if total > 0 { format!("{:.1} %", 100.0 * share) } else { "–".to_string() };
        svg.text(
            (x + CELL_W / 2.0, y + 26.0),
            &count.to_string(),
            TextStyle::new(16.0, ink).anchor(Anchor::Middle).bold(),
        );
        svg.text((x + CELL_W / 2.0, y + 44.0), &percent, TextStyle::new(11.5, ink).anchor(Anchor::Middle));
        svg.close_group();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_that_are_not_square_are_refused() {
        let c = |names: &[&str]| names.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(ConfusionFigure::new("t", "s", c(&[]), vec![]), Err(PlotError::ClassCount { classes: 0, max: 16 }));
        assert_eq!(
            ConfusionFigure::new("t", "s", c(&["a", "b"]), vec![vec![1, 2]]),
            Err(PlotError::RowCount { classes: 2, rows: 1 })
        );
        assert_eq!(
            ConfusionFigure::new("t", "s", c(&["a", "b"]), vec![vec![1, 2], vec![3]]),
            Err(PlotError::ColumnCount { row: 1, columns: 1, classes: 2 })
        );
        let ok = ConfusionFigure::new("t", "s", c(&["a", "b"]), vec![vec![1, 3], vec![0, 0]]).unwrap();
        let svg = ok.render();
        assert!(svg.contains(">25.0 %<") && svg.contains(">75.0 %<") && svg.contains(">–<"), "{svg}");
    }
}
