//! A heatmap as a standalone SVG: one cell per (row, column), filled on a sequential scale
//! (light for the low end, dark blue for the high end: lightness falls monotonically with
//! the value, so the order reads in grey too) and with its value written in, so a reader
//! never has to decode a colour. Written by hand rather than through plotters: the text is
//! the point, and a test can read it back.

use std::fmt::Write as _;
use std::path::Path;

/// The two ends of the colour scale, low value first.
const LOW: (f64, f64, f64) = (247.0, 251.0, 255.0);
const HIGH: (f64, f64, f64) = (8.0, 48.0, 107.0);
const CELL_W: f64 = 86.0;
const CELL_H: f64 = 42.0;
const LEFT: f64 = 110.0;
/// The top margin with a one-line subtitle (the y axis's name on its own line above the
/// column labels, so a long name with its unit never runs into them); each further
/// subtitle line adds [`LINE`].
const TOP: f64 = 93.0;
const LINE: f64 = 15.0;
const BOTTOM: f64 = 56.0;
const RIGHT: f64 = 24.0;

/// What a heatmap shows. `values[row][column]`; `None` is a cell without runs (drawn grey,
/// written "-").
#[derive(Debug, Clone)]
pub struct Heatmap {
    pub title: String,
    /// Lines under the title (the conditions: run length, dt, seed, ...), `\n` between.
    pub subtitle: String,
    /// Named across the top and below the grid.
    pub x_label: String,
    pub columns: Vec<String>,
    /// Named beside the rows.
    pub y_label: String,
    pub rows: Vec<String>,
    pub values: Vec<Vec<Option<f64>>>,
    /// The values the scale's two ends stand for (a share: 0 and 1).
    pub range: (f64, f64),
    /// How a value is written in its cell.
    pub format: fn(f64) -> String,
}

/// A share written as a whole percentage: `0.9` is "90%".
pub fn percent(v: f64) -> String {
    format!("{:.0}%", v * 100.0)
}

/// The fill of `v` on the scale `range` (clamped): a straight line from [`LOW`] to
/// [`HIGH`] in RGB, every channel falling, so lightness falls with `v`.
pub fn colour(v: f64, range: (f64, f64)) -> (u8, u8, u8) {
    let span = range.1 - range.0;
    let t = if span > 0.0 {
        ((v - range.0) / span).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let mix = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    (mix(LOW.0, HIGH.0), mix(LOW.1, HIGH.1), mix(LOW.2, HIGH.2))
}

/// Relative luminance (sRGB weights, no gamma): what picks the text colour of a cell.
pub fn luminance((r, g, b): (u8, u8, u8)) -> f64 {
    (0.2126 * r as f64 + 0.7152 * g as f64 + 0.0722 * b as f64) / 255.0
}

/// Text safe inside an SVG element or attribute.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl Heatmap {
    /// The SVG document.
    pub fn svg(&self) -> String {
        let (nr, nc) = (self.rows.len(), self.columns.len());
        let top = self.top();
        // Wide enough for the title and the subtitle lines (about 9 and 6 px a character).
        let text_w = self
            .subtitle
            .lines()
            .map(|l| l.chars().count() as f64 * 6.0)
            .fold(self.title.chars().count() as f64 * 9.0, f64::max)
            .max(self.y_label.chars().count() as f64 * 7.5)
            + 20.0;
        let width = (LEFT + CELL_W * nc as f64 + RIGHT).max(text_w).ceil();
        let height = top + CELL_H * nr as f64 + BOTTOM;
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        self.header(&mut s, width);
        for (r, label) in self.rows.iter().enumerate() {
            let y = top + CELL_H * (r as f64 + 0.5);
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{y}" font-size="13" text-anchor="end" dominant-baseline="middle">{}</text>"#,
                LEFT - 8.0,
                escape(label)
            );
            for c in 0..nc {
                let v = self
                    .values
                    .get(r)
                    .and_then(|row| row.get(c))
                    .copied()
                    .flatten();
                self.cell(&mut s, r, c, v);
            }
        }
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">{}</text>"#,
            LEFT + CELL_W * nc as f64 / 2.0,
            height - 14.0,
            escape(&self.x_label)
        );
        let _ = writeln!(s, "</svg>");
        s
    }

    /// Title, subtitle, the y label and the column labels.
    fn header(&self, s: &mut String, width: f64) {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="16" font-weight="bold" text-anchor="middle">{}</text>"#,
            width / 2.0,
            escape(&self.title)
        );
        for (k, line) in self.subtitle.lines().enumerate() {
            let _ = writeln!(
                s,
                r##"<text x="{}" y="{}" font-size="11" fill="#444" text-anchor="middle">{}</text>"##,
                width / 2.0,
                40.0 + LINE * k as f64,
                escape(line)
            );
        }
        let top = self.top();
        let _ = writeln!(
            s,
            r#"<text x="8" y="{}" font-size="12" font-weight="bold">{}</text>"#,
            top - 8.0 - LINE,
            escape(&self.y_label)
        );
        for (c, label) in self.columns.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<text x="{}" y="{}" font-size="13" text-anchor="middle">{}</text>"#,
                LEFT + CELL_W * (c as f64 + 0.5),
                top - 8.0,
                escape(label)
            );
        }
    }

    /// Where the grid starts: below the title and every subtitle line.
    fn top(&self) -> f64 {
        TOP + LINE * (self.subtitle.lines().count().max(1) - 1) as f64
    }

    fn cell(&self, s: &mut String, r: usize, c: usize, v: Option<f64>) {
        let (x, y) = (LEFT + CELL_W * c as f64, self.top() + CELL_H * r as f64);
        let (fill, text, ink) = match v {
            Some(v) => {
                let rgb = colour(v, self.range);
                let ink = if luminance(rgb) < 0.5 {
                    "white"
                } else {
                    "black"
                };
                (
                    format!("rgb({},{},{})", rgb.0, rgb.1, rgb.2),
                    (self.format)(v),
                    ink,
                )
            }
            None => ("rgb(220,220,220)".to_string(), "-".to_string(), "black"),
        };
        let _ = writeln!(
            s,
            r#"<rect x="{x}" y="{y}" width="{CELL_W}" height="{CELL_H}" fill="{fill}" stroke="white" stroke-width="2"/>"#
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" font-size="14" fill="{ink}" text-anchor="middle" dominant-baseline="middle">{}</text>"#,
            x + CELL_W / 2.0,
            y + CELL_H / 2.0,
            escape(&text)
        );
    }

    /// Writes the SVG to `path`, naming the path in the error.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        std::fs::write(path, self.svg())
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> Heatmap {
        Heatmap {
            title: "strict success <robust-nsb>".into(),
            subtitle: "20 maps\ndt 0.01 s".into(),
            x_label: "sensing delay (ms)".into(),
            columns: vec!["0".into(), "50".into()],
            y_label: "loss".into(),
            rows: vec!["0".into(), "0.1".into()],
            values: vec![vec![Some(1.0), Some(0.95)], vec![Some(0.5), None]],
            range: (0.0, 1.0),
            format: percent,
        }
    }

    /// Every cell's value is written in it as text, labels and title included (escaped).
    #[test]
    fn values_and_labels_are_written_as_text() {
        let svg = map().svg();
        assert!(svg.starts_with("<svg"));
        for text in [
            ">100%<",
            ">95%<",
            ">50%<",
            ">-<",
            ">sensing delay (ms)<",
            ">0.1<",
        ] {
            assert!(svg.contains(text), "{text} missing from {svg}");
        }
        assert!(svg.contains("strict success &lt;robust-nsb&gt;"));
        assert_eq!(svg.matches("<rect x=").count(), 4, "one rect per cell");
    }

    /// The scale is monotone: every channel and the lightness fall as the value rises, and
    /// values outside the range take its ends.
    #[test]
    fn colour_scale_is_monotone() {
        let steps: Vec<(u8, u8, u8)> = (0..=100)
            .map(|k| colour(k as f64 / 100.0, (0.0, 1.0)))
            .collect();
        for w in steps.windows(2) {
            assert!(
                w[1].0 <= w[0].0 && w[1].1 <= w[0].1 && w[1].2 <= w[0].2,
                "{w:?}"
            );
            assert!(luminance(w[1]) <= luminance(w[0]));
        }
        assert!(
            luminance(steps[0]) - luminance(steps[100]) > 0.7,
            "the ends differ clearly"
        );
        assert_eq!(colour(-1.0, (0.0, 1.0)), steps[0]);
        assert_eq!(colour(2.0, (0.0, 1.0)), steps[100]);
        // Dark cells get white text, light cells black.
        let svg = map().svg();
        assert!(
            svg.contains(r#"fill="white" text-anchor="middle" dominant-baseline="middle">100%"#)
        );
        assert!(svg.contains(r#"fill="black" text-anchor="middle" dominant-baseline="middle">-"#));
    }
}
