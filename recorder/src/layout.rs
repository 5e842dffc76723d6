//! The Foxglove / Lichtblick layout for a recording: a top-down 3D view framed on where the
//! robots went (start to goal, with a margin: [`framing`]), plots of robots reached and
//! minimum distances with fixed y-axes, the mode transitions of the first robots in the 3D
//! view's colours (`palette.rs`), and a table of the events up to the current time (which a
//! Log panel cannot show after a seek; see `recent.rs`). Written beside every recording
//! (`<name>.layout.json`); `foxglove/layout.json` is this layout for the shipped scenarios'
//! 100 x 100 world, framed on all of it (a test keeps the two equal).
//!
//! Keys as Lichtblick 1.10 reads them: a panel's title is `foxglovePanelTitle`; the 3D
//! panel's transform display lives under `scene.transforms`, and each robot frame is hidden
//! under `transforms`, so no frame axis, label or line to the world origin covers the robots.

use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Robot frames hidden by the shipped layout: every robot of the shipped scenarios.
pub const SHIPPED_ROBOTS: usize = 10;
/// The shipped scenarios' world.
pub const SHIPPED_BOUNDS: [[f64; 2]; 2] = [[0.0, 0.0], [100.0, 100.0]];
/// Robots whose mode rows the State Transitions panel shows.
const MODE_ROWS: usize = 4;
/// Width over height of the layout's 3D panel (60% of the window's width, most of its
/// height: 1.1 on a 1600 x 1000 window). Lichtblick's orthographic camera shows `distance`
/// metres from top to bottom, so a box `w` wide and `h` high needs `max(h, w / ASPECT)`.
const ASPECT: f64 = 1.1;
/// The margin around where the robots went, as a share of the box's larger side, and at
/// least [`MIN_MARGIN`] metres.
const MARGIN: f64 = 0.08;
const MIN_MARGIN: f64 = 2.0;

/// What the 3D view is framed on: the box the robots moved in (`None` without frames) and
/// the rendezvous point with its reach radius, plus a margin. Without frames, the world's
/// bounds.
pub fn framing(
    moved: Option<[[f64; 2]; 2]>,
    rendezvous: [f64; 2],
    reach_radius: f64,
    bounds: [[f64; 2]; 2],
) -> [[f64; 2]; 2] {
    let Some([[x0, y0], [x1, y1]]) = moved else {
        return bounds;
    };
    let [cx, cy] = rendezvous;
    let r = reach_radius.max(0.0);
    let (x0, y0) = (x0.min(cx - r), y0.min(cy - r));
    let (x1, y1) = (x1.max(cx + r), y1.max(cy + r));
    let m = (MARGIN * (x1 - x0).max(y1 - y0)).max(MIN_MARGIN);
    [[x0 - m, y0 - m], [x1 + m, y1 + m]]
}

/// A recording's view: the world, the framed box and how many robots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub bounds: [[f64; 2]; 2],
    pub frame: [[f64; 2]; 2],
    pub robots: usize,
}

/// `<dir>/<stem>.layout.json` beside `recording`.
pub fn path_beside(recording: &Path) -> PathBuf {
    let stem = recording.file_stem().unwrap_or_default().to_string_lossy();
    recording.with_file_name(format!("{stem}.layout.json"))
}

/// The layout for a world with these bounds and robot count, framed on all of it.
pub fn for_world(bounds: [[f64; 2]; 2], robots: usize) -> Value {
    let [[x0, y0], [x1, y1]] = bounds;
    let centre = [(x0 + x1) / 2.0, (y0 + y1) / 2.0];
    for_view(&View {
        bounds,
        frame: framing(Some(bounds), centre, 0.0, bounds),
        robots,
    })
}

/// The orthographic camera's distance that shows `frame` whole in the 3D panel.
fn camera_distance(frame: [[f64; 2]; 2]) -> f64 {
    let [[x0, y0], [x1, y1]] = frame;
    (y1 - y0).max((x1 - x0) / ASPECT).max(1e-3)
}

/// The layout of one recording.
pub fn for_view(v: &View) -> Value {
    let rows = MODE_ROWS.min(v.robots.max(1));
    json!({
        "configById": {
            "3D!rendezvous": three_d(v),
            "Plot!reached": {
                "foxglovePanelTitle": "Robots reached",
                "paths": [{ "value": "/metrics.reached", "enabled": true, "timestampMethod": "receiveTime", "label": "robots reached" }],
                "minYValue": 0,
                "maxYValue": v.robots.max(1),
                "showXAxisLabels": true,
                "showYAxisLabels": true,
                "showLegend": false,
                "isSynced": true
            },
            "Plot!distances": {
                "foxglovePanelTitle": "Minimum distances so far (m)",
                "paths": [
                    { "value": "/metrics.min_robot_distance", "enabled": true, "timestampMethod": "receiveTime", "label": "between robots" },
                    { "value": "/metrics.min_obstacle_distance", "enabled": true, "timestampMethod": "receiveTime", "label": "to obstacles" }
                ],
                "minYValue": 0,
                "showXAxisLabels": true,
                "showYAxisLabels": true,
                "showLegend": true,
                "isSynced": true
            },
            "StateTransitions!modes": {
                "foxglovePanelTitle": format!("Modes of robots 0-{}", rows - 1),
                "paths": (0..rows)
                    .map(|i| json!({ "value": format!("/robots/state.robots[{i}].mode_label"), "timestampMethod": "receiveTime", "label": format!("r{i}") }))
                    .collect::<Vec<_>>(),
                "isSynced": true
            },
            "Table!events": {
                "foxglovePanelTitle": "Events up to now (newest first)",
                "topicPath": "/events/recent.events"
            }
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": { "speed": 1 },
        "layout": {
            "first": "3D!rendezvous",
            "second": {
                "first": { "first": "Plot!reached", "second": "Plot!distances", "direction": "column" },
                "second": { "first": "StateTransitions!modes", "second": "Table!events", "direction": "column", "splitPercentage": 55 },
                "direction": "column",
                "splitPercentage": 42
            },
            "direction": "row",
            "splitPercentage": 60
        }
    })
}

/// The 3D panel: orthographic, looking straight down on the world frame, centred on the
/// framed box and scaled to it, with a grid over the world's bounds.
fn three_d(v: &View) -> Value {
    let [[x0, y0], [x1, y1]] = v.bounds;
    let (w, h) = (x1 - x0, y1 - y0);
    let world_side = w.max(h);
    let step = grid_step(world_side);
    let [[f0, g0], [f1, g1]] = v.frame;
    let frames: serde_json::Map<String, Value> = (0..v.robots)
        .map(|i| (format!("frame:robot_{i}"), json!({ "visible": false })))
        .collect();
    json!({
        "foxglovePanelTitle": "World (top-down)",
        "cameraState": {
            "perspective": false,
            "distance": camera_distance(v.frame),
            "phi": 0.001,
            "thetaOffset": 0,
            "targetOffset": [(f0 + f1) / 2.0, (g0 + g1) / 2.0, 0],
            "target": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000.0_f64.max(10.0 * world_side)
        },
        "followMode": "follow-none",
        "followTf": "world",
        "scene": {
            "enableStats": false,
            "backgroundColor": "#ffffff",
            "labelScaleFactor": 1,
            "transforms": { "showLabel": false, "axisScale": 0.3, "lineWidth": 0.5, "lineColor": "#e0e0e0" }
        },
        "transforms": frames,
        "topics": {
            "/world/static": { "visible": true },
            "/robots/markers": { "visible": true },
            "/robots/trails": { "visible": true },
            "/robots/sensing": { "visible": false }
        },
        "layers": {
            "grid": {
                "visible": true,
                "layerId": "foxglove.Grid",
                "size": (world_side / step).ceil() * step,
                "divisions": (world_side / step).ceil() as u64,
                "position": [x0 + w / 2.0, y0 + h / 2.0, 0],
                "color": "#dddddd",
                "frameId": "world",
                "order": 1
            }
        },
        "publish": { "type": "point" }
    })
}

/// A round grid spacing giving about ten lines across `side`.
fn grid_step(side: f64) -> f64 {
    let raw = (side / 10.0).max(1e-3);
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

/// Writes the layout for a recording beside it.
pub fn write_beside(recording: &Path, view: &View) -> std::io::Result<PathBuf> {
    let path = path_beside(recording);
    let text = serde_json::to_string_pretty(&for_view(view)).map_err(std::io::Error::other)?;
    std::fs::write(&path, text + "\n")?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_is_centred_on_the_bounds_and_scaled_to_them() {
        let l = for_world([[-50.0, 0.0], [150.0, 100.0]], 3);
        let cam = &l["configById"]["3D!rendezvous"]["cameraState"];
        assert_eq!(cam["targetOffset"], json!([50.0, 50.0, 0]));
        // 200 x 100 plus 8% of 200 on every side, 232 wide: 232 / 1.1 > 132 high.
        assert_eq!(cam["distance"], json!(232.0 / ASPECT));
        let hidden = &l["configById"]["3D!rendezvous"]["transforms"];
        assert_eq!(hidden.as_object().unwrap().len(), 3);
        assert_eq!(grid_step(100.0), 10.0);
        assert_eq!(grid_step(200.0), 20.0);
    }

    /// `RDV_WRITE_LAYOUT=1 cargo test -p recorder layout` rewrites `foxglove/layout.json`.
    #[test]
    fn the_shipped_layout_is_this_layout_for_the_shipped_world() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../foxglove/layout.json");
        let want = serde_json::to_string_pretty(&for_world(SHIPPED_BOUNDS, SHIPPED_ROBOTS))
            .unwrap()
            + "\n";
        if std::env::var_os("RDV_WRITE_LAYOUT").is_some() {
            std::fs::write(&shipped, &want).unwrap();
        }
        assert_eq!(
            std::fs::read_to_string(&shipped).unwrap(),
            want,
            "regenerate with RDV_WRITE_LAYOUT=1"
        );
    }

    #[test]
    fn every_panel_has_a_title_lichtblick_reads() {
        let l = for_world(SHIPPED_BOUNDS, SHIPPED_ROBOTS);
        for (id, cfg) in l["configById"].as_object().unwrap() {
            assert!(cfg["foxglovePanelTitle"].is_string(), "{id}");
            assert!(cfg.get("title").is_none(), "{id}");
        }
        let rows = l["configById"]["StateTransitions!modes"]["paths"]
            .as_array()
            .unwrap();
        assert_eq!(rows.len(), 4);
    }

    #[test]
    fn the_view_is_framed_on_where_the_robots_went_and_the_goal_with_a_margin() {
        // Fig. 8: robots from (16..20, 37..43) to the goal (70, 40), reach radius 3.
        let moved = Some([[16.0, 36.0], [72.0, 44.0]]);
        let f = framing(moved, [70.0, 40.0], 3.0, SHIPPED_BOUNDS);
        let m = MARGIN * 57.0;
        assert_eq!(f, [[16.0 - m, 36.0 - m], [73.0 + m, 44.0 + m]]);
        let l = for_view(&View {
            bounds: SHIPPED_BOUNDS,
            frame: f,
            robots: 4,
        });
        let cam = &l["configById"]["3D!rendezvous"]["cameraState"];
        assert_eq!(cam["targetOffset"], json!([44.5, 40.0, 0]));
        assert_eq!(cam["distance"], json!((57.0 + 2.0 * m) / ASPECT));
        // Well inside the world: the robots are bigger than in the unframed view.
        assert!(cam["distance"].as_f64().unwrap() < 0.7 * 100.0);
        // A small group: the margin is at least MIN_MARGIN.
        let tiny = framing(
            Some([[5.0, 5.0], [6.0, 6.0]]),
            [6.0, 6.0],
            0.5,
            SHIPPED_BOUNDS,
        );
        assert_eq!(tiny[0], [5.0 - MIN_MARGIN, 5.0 - MIN_MARGIN]);
        // No frames: the world.
        assert_eq!(
            framing(None, [1.0, 1.0], 1.0, SHIPPED_BOUNDS),
            SHIPPED_BOUNDS
        );
    }

    #[test]
    fn every_plot_has_a_fixed_y_axis_and_events_show_up_to_now() {
        let l = for_world(SHIPPED_BOUNDS, 64);
        let c = &l["configById"];
        assert_eq!(c["Plot!reached"]["minYValue"], 0);
        assert_eq!(c["Plot!reached"]["maxYValue"], 64);
        assert_eq!(c["Plot!distances"]["minYValue"], 0);
        for id in ["Plot!reached", "Plot!distances"] {
            assert_eq!(c[id]["showYAxisLabels"], true, "{id}");
        }
        assert_eq!(c["Table!events"]["topicPath"], "/events/recent.events");
        let first = &c["StateTransitions!modes"]["paths"][0]["value"];
        assert_eq!(first, "/robots/state.robots[0].mode_label");
    }
}
