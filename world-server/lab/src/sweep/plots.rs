//! `sweep`'s SVG plots: the share of successful runs against one swept value, one line per
//! controller, and the distribution of time to consensus. They read [`Row`]s only, so a
//! merged sweep draws the same plots as an unsharded one.

use crate::sweep::Row;
use std::collections::BTreeMap;
use std::path::Path;

/// Share of successful runs ([`crate::sweep::RowStats::success`]), per controller and
/// value of the swept column `x` (rows without a number there are left out).
pub fn share_by(rows: &[Row], x: &str) -> BTreeMap<String, Vec<(f64, f64)>> {
    let mut acc: BTreeMap<String, BTreeMap<u64, (f64, usize, usize)>> = BTreeMap::new();
    for r in rows {
        let Some(v) = r.value(x).and_then(|s| s.parse::<f64>().ok()) else {
            continue;
        };
        let e = acc
            .entry(r.controller().to_string())
            .or_default()
            .entry(v.to_bits())
            .or_insert((v, 0, 0));
        e.1 += r.stats.success as usize;
        e.2 += 1;
    }
    acc.into_iter()
        .map(|(c, m)| {
            let mut pts: Vec<(f64, f64)> = m
                .into_values()
                .map(|(v, ok, n)| (v, ok as f64 / n as f64))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            (c, pts)
        })
        .collect()
}

const COLORS: [plotters::style::RGBColor; 6] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
    plotters::style::RGBColor(214, 39, 40),
    plotters::style::RGBColor(148, 103, 189),
    plotters::style::RGBColor(140, 86, 75),
];

/// One line per series of `share of runs` (0 to 1) against `x`; `markers` draws the points.
fn share_chart(
    path: &Path,
    caption: &str,
    x_desc: &str,
    x: (f64, f64),
    series: &[(String, Vec<(f64, f64)>)],
    markers: bool,
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<_>| format!("{e:?}");
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(e)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x.0..x.1, 0.0..1.05)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("share of runs")
        .draw()
        .map_err(e)?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(e)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        if markers {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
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

/// A line chart of the share of runs with every robot in against one swept value.
pub fn share_plot(
    series: &BTreeMap<String, Vec<(f64, f64)>>,
    x_name: &str,
    path: &Path,
) -> Result<(), String> {
    let (lo, hi) = series
        .values()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let x = if hi > lo {
        (lo, hi)
    } else if hi == lo {
        (lo - 1.0, hi + 1.0)
    } else {
        // No points at all (an empty shard).
        (0.0, 1.0)
    };
    let series: Vec<(String, Vec<(f64, f64)>)> =
        series.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    share_chart(
        path,
        &format!("Runs with every robot in, settled, no contact vs {x_name}"),
        x_name,
        x,
        &series,
        true,
    )
}

/// The distribution of time to consensus per controller (runs that reached it), as
/// cumulative curves.
pub fn consensus_plot(rows: &[Row], path: &Path) -> Result<(), String> {
    let mut by: BTreeMap<String, (Vec<f64>, usize)> = BTreeMap::new();
    for r in rows {
        let entry = by.entry(r.controller().to_string()).or_default();
        entry.1 += 1;
        if let Some(t) = r.stats.times.to_consensus {
            entry.0.push(t);
        }
    }
    let t_max = rows.iter().map(|r| r.stats.times.run).fold(1.0, f64::max);
    let series: Vec<(String, Vec<(f64, f64)>)> = by
        .into_iter()
        .map(|(name, (mut ts, n))| {
            ts.sort_by(f64::total_cmp);
            let mut pts = vec![(0.0, 0.0)];
            for (i, t) in ts.iter().enumerate() {
                pts.push((*t, i as f64 / n as f64));
                pts.push((*t, (i + 1) as f64 / n as f64));
            }
            pts.push((t_max, ts.len() as f64 / n as f64));
            (name, pts)
        })
        .collect();
    share_chart(
        path,
        "Time to consensus (share of runs done by then)",
        "simulated seconds",
        (0.0, t_max),
        &series,
        false,
    )
}
