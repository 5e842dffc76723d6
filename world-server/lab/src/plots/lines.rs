//! A line chart of shares (0 to 1) against one numeric value, one labelled line per series:
//! a sweep's outcome shares against its one swept axis, one line per controller, and the
//! distribution of time to consensus. Drawn through plotters (the axes and their ticks are
//! its job); the heatmap ([`super::heatmap`]) is the chart for two axes at once.

use std::path::Path;

/// One line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Its legend entry.
    pub name: String,
    /// `(x, share)` points, drawn in order.
    pub points: Vec<(f64, f64)>,
}

/// What a line chart shows.
#[derive(Debug, Clone)]
pub struct Lines {
    pub title: String,
    /// The x axis's name, with its unit.
    pub x_label: String,
    /// The x range shown; [`Lines::fit_x`] takes it from the points.
    pub x: (f64, f64),
    pub series: Vec<Series>,
    /// Draw each point as a dot (sampled values) or only the line (a step curve).
    pub markers: bool,
}

/// Distinguishable line colours (matplotlib's first six).
const COLORS: [plotters::style::RGBColor; 6] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(214, 39, 40),
    plotters::style::RGBColor(148, 103, 189),
    plotters::style::RGBColor(140, 86, 75),
];

impl Lines {
    /// The x range over every point: one unit either side of a single value, `0..1` when
    /// there are no points at all (an empty shard).
    pub fn fit_x(series: &[Series]) -> (f64, f64) {
        let (lo, hi) = series
            .iter()
            .flat_map(|s| &s.points)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.0), b.max(p.0))
            });
        if hi > lo {
            (lo, hi)
        } else if hi == lo {
            (lo - 1.0, hi + 1.0)
        } else {
            (0.0, 1.0)
        }
    }

    /// Writes the SVG to `path`, naming the path in the error.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        self.draw(path)
            .map_err(|e| format!("cannot draw {}: {e}", path.display()))
    }

    fn draw(&self, path: &Path) -> Result<(), String> {
        use plotters::prelude::*;
        let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
        let root = SVGBackend::new(path, (760, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, ("sans-serif", 16))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(self.x.0..self.x.1, 0.0..1.05)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc("share of runs")
            .draw()
            .map_err(e)?;
        for (k, s) in self.series.iter().enumerate() {
            let c = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(e)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            if self.markers {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 4, c.filled())))
                    .map_err(e)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(e)?;
        root.present().map_err(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(points: &[(f64, f64)]) -> Vec<Series> {
        vec![Series {
            name: "a".into(),
            points: points.to_vec(),
        }]
    }

    #[test]
    fn the_x_range_fits_the_points() {
        assert_eq!(Lines::fit_x(&series(&[(5.0, 0.1), (0.0, 1.0)])), (0.0, 5.0));
        assert_eq!(Lines::fit_x(&series(&[(2.0, 0.5)])), (1.0, 3.0));
        assert_eq!(Lines::fit_x(&[]), (0.0, 1.0));
    }

    /// The title, the axis name with its unit and every series' name are in the SVG.
    #[test]
    fn labels_are_written() {
        let dir = std::env::temp_dir().join(format!("rdv-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("l.svg");
        let mut s = series(&[(0.0, 1.0), (50.0, 0.5)]);
        s.push(Series {
            name: "robust-nsb".into(),
            points: vec![(0.0, 0.2)],
        });
        Lines {
            title: "strict success vs delay".into(),
            x_label: "sensing_delay_ms (ms)".into(),
            x: Lines::fit_x(&s),
            series: s,
            markers: true,
        }
        .write(&path)
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        for text in [
            "strict success vs delay",
            "sensing_delay_ms (ms)",
            "robust-nsb",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert!(
            Lines {
                title: String::new(),
                x_label: String::new(),
                x: (0.0, 1.0),
                series: vec![],
                markers: false,
            }
            .write(Path::new("/nonexistent-dir/x.svg"))
            .unwrap_err()
            .contains("/nonexistent-dir/x.svg")
        );
    }
}
