//! `recorder plot`: a top-down picture of a recorded run (SVG, or PNG for `.png` names):
//! obstacles, rendezvous point and reach radius, every robot's trajectory, final positions
//! (filled when the robot arrived, a cross when it did not).

use crate::info::{ObstacleInfo, WorldInfo};
use crate::read::{McapFile, ReadError};
use crate::recording::WORLD_ATTACHMENT;
use mcap::records::Record;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// The input is bad (exit 2).
    #[error("{0}")]
    Read(#[from] ReadError),
    /// The output name asks for a format we do not draw (exit 2).
    #[error("{}: cannot write that format; give a name ending in .svg or .png", .0.display())]
    Format(PathBuf),
    /// The output's folder does not exist (exit 2): said plainly, before reading the input,
    /// instead of the drawing library's `BackendError(DrawingError(Os ...))`.
    #[error("cannot write {}: the folder {} does not exist (create it, or choose another -o)", .0.display(), .0.parent().map_or_else(String::new, |d| d.display().to_string()))]
    NoFolder(PathBuf),
    #[error("{0}")]
    Invalid(String),
    #[error("drawing: {0}")]
    Draw(String),
}

/// The picture formats `recorder plot` writes, chosen by the output name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    /// Without text: no font is built in for bitmaps.
    Png,
}

impl Format {
    /// `.svg` or `.png` (any case); anything else is refused before reading the input.
    pub fn of(output: &Path) -> Result<Self, PlotError> {
        match output.extension().map(|e| e.to_ascii_lowercase()) {
            Some(e) if e == "svg" => Ok(Format::Svg),
            Some(e) if e == "png" => Ok(Format::Png),
            _ => Err(PlotError::Format(output.to_path_buf())),
        }
    }
}

/// The trajectories in a recording, from its `/robots/state` messages.
pub struct Tracks {
    pub info: WorldInfo,
    pub paths: Vec<Vec<(f64, f64)>>,
    pub reached: Vec<bool>,
    /// Set when the file was cut off or broken: what was read comes before this point.
    pub damage: Option<ReadError>,
    /// Simulated time of the last state read, seconds.
    pub last_time: f64,
}

/// Reads the world attachment and every robot's path; a cut-off file gives what it holds,
/// with `damage` saying where it stops.
pub fn read_tracks(path: &Path) -> Result<Tracks, PlotError> {
    tracks_of(&McapFile::open(path)?)
}

/// [`read_tracks`] of a file already read (the fuzz harness feeds it bytes).
pub fn tracks_of(file: &McapFile) -> Result<Tracks, PlotError> {
    let mut info: Option<WorldInfo> = None;
    let mut state_channels = std::collections::BTreeSet::new();
    let mut states: Vec<serde_json::Value> = Vec::new();
    let mut info_at = 0;
    let ending = file.walk(|at, r| match r {
        Record::Attachment { header, data, .. } if header.name == WORLD_ATTACHMENT => {
            info = serde_json::from_slice(&data).ok();
            info_at = at;
        }
        Record::Channel(c) if c.topic == "/robots/state" => {
            state_channels.insert(c.id);
        }
        Record::Message { header, data } if state_channels.contains(&header.channel_id) => {
            if let Ok(v) = serde_json::from_slice(&data) {
                states.push(v);
            }
        }
        _ => {}
    });
    let damage = file.ending_error(&ending);
    let Some(info) = info else {
        return Err(damage
            .unwrap_or_else(|| file.missing(WORLD_ATTACHMENT))
            .into());
    };
    if let Err(what) = drawable(&info) {
        return Err(ReadError::Corrupt {
            path: file.path.clone(),
            at: info_at,
            what: format!("the {WORLD_ATTACHMENT} attachment {what}"),
        }
        .into());
    }
    let mut paths = vec![Vec::new(); info.robots];
    let mut reached = vec![false; info.robots];
    let mut last_time = 0.0;
    for v in &states {
        last_time = v["time"].as_f64().unwrap_or(last_time);
        for r in v["robots"].as_array().into_iter().flatten() {
            let i = r["id"].as_u64().unwrap_or(u64::MAX) as usize;
            if let (Some(p), Some(x), Some(y)) =
                (paths.get_mut(i), r["x"].as_f64(), r["y"].as_f64())
            {
                p.push((x, y));
                reached[i] = r["reached"].as_bool().unwrap_or(false);
            }
        }
    }
    Ok(Tracks {
        info,
        paths,
        reached,
        damage,
        last_time,
    })
}

/// The most robots a plot draws: far more than a run may have (100,000).
const MAX_PLOT_ROBOTS: usize = 1 << 20;

/// A world the plot can be sized from: a robot count that is not an allocation of
/// exabytes, finite bounds with min below max, a finite rendezvous ring and obstacles.
/// The attachment is JSON inside the file; a broken file may hold any numbers there.
fn drawable(info: &WorldInfo) -> Result<(), String> {
    if info.robots > MAX_PLOT_ROBOTS {
        return Err(format!(
            "says {} robots, more than a plot draws ({MAX_PLOT_ROBOTS})",
            info.robots
        ));
    }
    let [lo, hi] = info.bounds;
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !(finite(&[lo[0], lo[1], hi[0], hi[1]]) && lo[0] < hi[0] && lo[1] < hi[1]) {
        return Err(format!(
            "has bounds {lo:?} .. {hi:?}, not finite with min below max"
        ));
    }
    let ring = [info.rendezvous[0], info.rendezvous[1], info.reach_radius];
    let obstacles = info.obstacles.iter().all(|o| {
        outline(o)
            .iter()
            .all(|&(x, y)| x.is_finite() && y.is_finite())
    });
    if !(finite(&ring) && obstacles) {
        return Err("holds a rendezvous point, reach radius or obstacle that is not finite".into());
    }
    Ok(())
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// An obstacle's boundary as a polygon (circles with 64 corners).
fn outline(o: &ObstacleInfo) -> Vec<(f64, f64)> {
    match o {
        ObstacleInfo::Circle { center, radius } => (0..64)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 64.0;
                (center[0] + radius * a.cos(), center[1] + radius * a.sin())
            })
            .collect(),
        ObstacleInfo::Rectangle { min, max, angle } => {
            let (cx, cy) = ((min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0);
            let (hx, hy) = ((max[0] - min[0]) / 2.0, (max[1] - min[1]) / 2.0);
            let (s, c) = angle.sin_cos();
            [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
                .iter()
                .map(|&(x, y)| (cx + c * x - s * y, cy + s * x + c * y))
                .collect()
        }
        ObstacleInfo::Polygon { points } => points.iter().map(|p| (p[0], p[1])).collect(),
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    t: &Tracks,
    text: bool,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| PlotError::Draw(format!("{e:?}"));
    root.fill(&WHITE).map_err(err)?;
    let b = t.info.bounds;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(20);
    if text {
        builder.caption(
            format!(
                "{}: {} ({}), {} of {} reached",
                t.info.scenario,
                t.info.controller,
                t.info.circulation,
                t.reached.iter().filter(|r| **r).count(),
                t.reached.len()
            ),
            ("sans-serif", 18),
        );
        builder.x_label_area_size(30).y_label_area_size(40);
    }
    let mut chart = builder
        .build_cartesian_2d(b[0][0]..b[1][0], b[0][1]..b[1][1])
        .map_err(err)?;
    if text {
        chart.configure_mesh().disable_mesh().draw().map_err(err)?;
    }
    let area: &DrawingArea<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>> = chart.plotting_area();
    let green = RGBColor(150, 200, 150).filled();
    for o in &t.info.obstacles {
        area.draw(&Polygon::new(outline(o), green)).map_err(err)?;
    }
    let c = t.info.rendezvous;
    let purple = RGBColor(140, 50, 190);
    let ring: Vec<(f64, f64)> = (0..=64)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 64.0;
            (
                c[0] + t.info.reach_radius * a.cos(),
                c[1] + t.info.reach_radius * a.sin(),
            )
        })
        .collect();
    area.draw(&PathElement::new(ring, purple.stroke_width(1)))
        .map_err(err)?;
    area.draw(&Circle::new((c[0], c[1]), 5, purple.filled()))
        .map_err(err)?;
    for (i, p) in t.paths.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        // At most ~1500 points per path keeps the SVG small without visible loss.
        let step = (p.len() / 1500).max(1);
        let mut thin: Vec<(f64, f64)> = p.iter().step_by(step).copied().collect();
        thin.extend(p.last().copied());
        area.draw(&PathElement::new(thin, col.stroke_width(2)))
            .map_err(err)?;
        if let (Some(&start), Some(&end)) = (p.first(), p.last()) {
            area.draw(&Circle::new(start, 3, col.stroke_width(1)))
                .map_err(err)?;
            if t.reached[i] {
                area.draw(&Circle::new(end, 5, col.filled())).map_err(err)?;
            } else {
                area.draw(&Cross::new(end, 7, RED.stroke_width(3)))
                    .map_err(err)?;
            }
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// Writes the plot of `input` to `output` (PNG when it ends in `.png`, SVG for `.svg`).
/// A cut-off input is still drawn; the returned tracks say where it stopped.
pub fn plot(input: &Path, output: &Path) -> Result<Tracks, PlotError> {
    let format = Format::of(output)?;
    if output
        .parent()
        .is_some_and(|d| !d.as_os_str().is_empty() && !d.is_dir())
    {
        return Err(PlotError::NoFolder(output.to_path_buf()));
    }
    let tracks = read_tracks(input)?;
    match format {
        Format::Png => draw(
            BitMapBackend::new(output, (900, 900)).into_drawing_area(),
            &tracks,
            false,
        )?,
        Format::Svg => draw(
            SVGBackend::new(output, (900, 900)).into_drawing_area(),
            &tracks,
            true,
        )?,
    }
    Ok(tracks)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(robots: usize, bounds: [[f64; 2]; 2]) -> WorldInfo {
        WorldInfo {
            scenario: "t".into(),
            description: None,
            scenario_file: None,
            scenario_text: None,
            bounds,
            dt: 0.01,
            seed: 1,
            robots,
            radius: 0.5,
            safe_distance: 2.0,
            sensing_range: 4.0,
            rendezvous: [5.0, 5.0],
            reach_radius: 1.0,
            controller: "nsb".into(),
            circulation: "paper".into(),
            obstacles: vec![],
            settings: Default::default(),
        }
    }

    #[test]
    fn a_world_attachment_that_cannot_size_a_plot_is_refused() {
        let b = [[0.0, 0.0], [10.0, 10.0]];
        assert!(drawable(&world(10, b)).is_ok());
        // A robot count from a corrupt attachment once sized two vectors: an abort.
        let e = drawable(&world(usize::MAX / 8, b)).unwrap_err();
        assert!(e.contains("robots"), "{e}");
        assert!(drawable(&world(10, [[0.0, 0.0], [f64::INFINITY, 10.0]])).is_err());
        assert!(drawable(&world(10, [[10.0, 0.0], [0.0, 10.0]])).is_err());
    }

    #[test]
    fn a_missing_output_folder_is_named_plainly_before_the_input_is_read() {
        let out = Path::new("no-such-folder-rdv/sub/x.svg");
        let e = plot(Path::new("no-such-input.mcap"), out)
            .err()
            .expect("refused");
        assert!(matches!(e, PlotError::NoFolder(_)), "{e:?}");
        assert_eq!(
            e.to_string(),
            "cannot write no-such-folder-rdv/sub/x.svg: the folder no-such-folder-rdv/sub does not exist (create it, or choose another -o)"
        );
    }
}
