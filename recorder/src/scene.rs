//! Foxglove scene messages: each one a complete snapshot of its topic, in the `world` frame,
//! so seeking (which backfills only the latest message per topic) always shows everything.

use crate::info::{ObstacleInfo, WorldInfo};
use crate::labels::{self, Label, Labels};
use crate::palette;
use crate::triangulate::triangulate;
use foxglove::messages::line_primitive::Type as LineType;
use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneEntityDeletion, SceneUpdate,
    TextPrimitive, Timestamp, TriangleListPrimitive, Vector3,
};
use shared_types::frame::{FLAG_AGENT_DOWN, RobotFrame};
use shared_types::{Mode, Point2};
use std::collections::VecDeque;
use std::fmt::Write as _;

pub const FRAME: &str = "world";

pub fn timestamp(log_time: u64) -> Timestamp {
    Timestamp::new(
        (log_time / 1_000_000_000) as u32,
        (log_time % 1_000_000_000) as u32,
    )
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// Body colour per behaviour mode: the mode timeline's colour of it (see [`palette`]; the
/// legend is in README).
pub fn mode_color(mode: Mode) -> Color {
    let [r, g, b] = palette::mode_rgb(mode);
    rgba(
        f64::from(r) / 255.0,
        f64::from(g) / 255.0,
        f64::from(b) / 255.0,
        1.0,
    )
}

/// A robot's id label (see [`labels`]): billboard text of a fixed pixel height; `text` is
/// the id written out (its buffer reused from the frame before).
fn id_label(l: &Label, text: String) -> TextPrimitive {
    let [r, g, b] = labels::LABEL_RGB;
    TextPrimitive {
        pose: Some(pose(l.at.x, l.at.y, 0.4, 0.0)),
        billboard: true,
        font_size: l.px,
        scale_invariant: true,
        color: Some(rgba(
            f64::from(r) / 255.0,
            f64::from(g) / 255.0,
            f64::from(b) / 255.0,
            1.0,
        )),
        text,
    }
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: (yaw / 2.0).sin(),
            w: (yaw / 2.0).cos(),
        }),
    }
}

fn entity(id: String, ts: Timestamp) -> SceneEntity {
    SceneEntity {
        timestamp: Some(ts),
        frame_id: FRAME.into(),
        id,
        ..Default::default()
    }
}

fn replace_all(ts: Timestamp, entities: Vec<SceneEntity>) -> SceneUpdate {
    SceneUpdate {
        deletions: vec![SceneEntityDeletion {
            timestamp: Some(ts),
            r#type: 1,
            id: String::new(),
        }],
        entities,
    }
}

fn p3(x: f64, y: f64, z: f64) -> Point3 {
    Point3 { x, y, z }
}

/// A line in the world frame: `thickness` wide (m), its `points` joined as `kind` says (a
/// strip, a closed loop, or pairs).
fn line(kind: LineType, thickness: f64, points: Vec<Point3>, color: Color) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
        thickness,
        points,
        color: Some(color),
        ..Default::default()
    }
}

/// A circle of radius `r` around `c`, just above the ground: a closed line of `n` segments.
fn circle(c: Point2, r: f64, n: usize, thickness: f64, color: Color) -> LinePrimitive {
    let points = (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            p3(c.x + r * a.cos(), c.y + r * a.sin(), 0.02)
        })
        .collect();
    line(LineType::LineLoop, thickness, points, color)
}

/// `/world/static`: obstacles (concave polygons triangulated, with an outline), the
/// rendezvous point and its reach radius.
pub fn static_world(info: &WorldInfo, ts: Timestamp) -> SceneUpdate {
    let mut entities: Vec<SceneEntity> = info
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| obstacle(i, o, ts))
        .collect();
    entities.push(rendezvous(info, ts));
    replace_all(ts, entities)
}

/// Obstacle `i`: a cylinder, a rotated cube, or a triangulated polygon with its outline.
fn obstacle(i: usize, o: &ObstacleInfo, ts: Timestamp) -> SceneEntity {
    let grey = rgba(0.55, 0.75, 0.55, 0.9);
    let mut e = entity(String::new(), ts);
    match o {
        ObstacleInfo::Circle { center, radius } => {
            e.id = format!("obstacle/circle/{i}");
            e.cylinders.push(CylinderPrimitive {
                pose: Some(pose(center[0], center[1], 0.5, 0.0)),
                size: Some(Vector3 {
                    x: 2.0 * radius,
                    y: 2.0 * radius,
                    z: 1.0,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(grey),
            });
        }
        ObstacleInfo::Rectangle { min, max, angle } => {
            e.id = format!("obstacle/rect/{i}");
            e.cubes.push(CubePrimitive {
                pose: Some(pose(
                    (min[0] + max[0]) / 2.0,
                    (min[1] + max[1]) / 2.0,
                    0.5,
                    *angle,
                )),
                size: Some(Vector3 {
                    x: max[0] - min[0],
                    y: max[1] - min[1],
                    z: 1.0,
                }),
                color: Some(grey),
            });
        }
        ObstacleInfo::Polygon { points } => {
            e.id = format!("obstacle/poly/{i}");
            polygon(&mut e, points, grey);
        }
    }
    e
}

/// A polygon as triangles (ear clipping, so concave shapes fill correctly) and an outline.
fn polygon(e: &mut SceneEntity, points: &[[f64; 2]], fill: Color) {
    let tris = triangulate(points);
    e.triangles.push(TriangleListPrimitive {
        pose: Some(pose(0.0, 0.0, 0.0, 0.0)),
        points: tris
            .iter()
            .flatten()
            .map(|&k| p3(points[k][0], points[k][1], 0.5))
            .collect(),
        color: Some(fill),
        ..Default::default()
    });
    let outline = points.iter().map(|p| p3(p[0], p[1], 0.55)).collect();
    e.lines.push(line(
        LineType::LineLoop,
        0.15,
        outline,
        rgba(0.2, 0.4, 0.2, 1.0),
    ));
}

/// The rendezvous point: a disc, its reach radius as a ring, and a label.
fn rendezvous(info: &WorldInfo, ts: Timestamp) -> SceneEntity {
    let purple = rgba(0.55, 0.2, 0.75, 1.0);
    let c = Point2::new(info.rendezvous[0], info.rendezvous[1]);
    let mut r = entity("rendezvous".into(), ts);
    r.cylinders.push(CylinderPrimitive {
        pose: Some(pose(c.x, c.y, 0.05, 0.0)),
        size: Some(Vector3 {
            x: 1.0,
            y: 1.0,
            z: 0.1,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(purple),
    });
    let reach = circle(c, info.reach_radius, 64, 0.1, rgba(0.55, 0.2, 0.75, 0.8));
    r.lines.push(reach);
    r.texts.push(TextPrimitive {
        // Below the reach ring, where no robot waits and no id label melts into it.
        pose: Some(pose(c.x, c.y - info.reach_radius - 1.5, 0.5, 0.0)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(purple),
        text: "rendezvous".into(),
    });
    r
}

/// `/tf`: `world -> robot_<i>` for every robot.
pub fn transforms(robots: &[RobotFrame], ts: Timestamp) -> FrameTransforms {
    let mut tf = FrameTransforms::default();
    transforms_into(&mut tf, robots, ts);
    tf
}

/// [`transforms`] written over the message of the frame before: the frame names are built
/// once, nothing is allocated once there are as many transforms as robots.
pub fn transforms_into(tf: &mut FrameTransforms, robots: &[RobotFrame], ts: Timestamp) {
    tf.transforms.truncate(robots.len());
    for i in tf.transforms.len()..robots.len() {
        tf.transforms.push(FrameTransform {
            parent_frame_id: FRAME.into(),
            child_frame_id: format!("robot_{i}"),
            rotation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }),
            ..Default::default()
        });
    }
    for (t, r) in tf.transforms.iter_mut().zip(robots) {
        t.timestamp = Some(ts);
        t.translation = Some(Vector3 {
            x: r.sensing.position.x,
            y: r.sensing.position.y,
            z: 0.0,
        });
    }
}

fn arrow(from: Point2, v: Point2, color: Color, z: f64) -> Option<ArrowPrimitive> {
    let len = v.norm();
    (len > 1e-3).then(|| ArrowPrimitive {
        pose: Some(pose(from.x, from.y, z, v.y.atan2(v.x))),
        shaft_length: len,
        shaft_diameter: 0.08,
        head_length: 0.3,
        head_diameter: 0.25,
        color: Some(color),
    })
}

/// `/robots/markers`: bodies coloured by mode, applied-velocity and commanded-velocity arrows,
/// id labels (`labels.rs`).
pub fn markers(info: &WorldInfo, robots: &[RobotFrame], ts: Timestamp) -> SceneUpdate {
    let mut m = SceneUpdate::default();
    markers_into(&mut m, info, robots, ts);
    m
}

/// [`markers`] written over the message of the frame before, entity by entity: ids and
/// primitives are built once and their fields overwritten, so a crowd's markers allocate
/// only for labels that appear. Every field is written each time: the message is the one
/// [`markers`] builds from nothing.
pub fn markers_into(m: &mut SceneUpdate, info: &WorldInfo, robots: &[RobotFrame], ts: Timestamp) {
    let [[x0, y0], [x1, y1]] = info.bounds;
    let policy = Labels::new(robots.len(), info.radius, (x1 - x0).max(y1 - y0));
    let mode_of = |r: &RobotFrame| Mode::from_u32(r.mode).unwrap_or(Mode::Missed);
    let placed = policy.place(robots.iter().map(|r| (r.sensing.position, mode_of(r))));
    let mut next = placed.iter().peekable();
    replace_all_into(m, ts);
    m.entities.truncate(robots.len());
    for i in m.entities.len()..robots.len() {
        m.entities.push(entity(format!("robot/{i}"), ts));
    }
    for (i, (e, r)) in m.entities.iter_mut().zip(robots).enumerate() {
        let x = r.sensing.position;
        let down = r.flags & FLAG_AGENT_DOWN != 0;
        e.timestamp = Some(ts);
        e.cylinders.truncate(1);
        let body = CylinderPrimitive {
            pose: Some(pose(x.x, x.y, 0.1, 0.0)),
            size: Some(Vector3 {
                x: 2.0 * info.radius,
                y: 2.0 * info.radius,
                z: 0.2,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Some(if down {
                rgba(0.8, 0.1, 0.1, 1.0)
            } else {
                mode_color(mode_of(r))
            }),
        };
        match e.cylinders.first_mut() {
            Some(c) => *c = body,
            None => e.cylinders.push(body),
        }
        e.arrows.clear();
        e.arrows
            .extend(arrow(x, r.velocity, rgba(0.1, 0.1, 0.1, 1.0), 0.25));
        e.arrows
            .extend(arrow(x, r.command, rgba(0.9, 0.2, 0.2, 0.8), 0.3));
        match next.next_if(|l| l.robot == i) {
            Some(l) => set_label(&mut e.texts, l),
            None => e.texts.clear(),
        }
    }
}

/// `texts` holds exactly the id label `l`, its string reused when it had one.
fn set_label(texts: &mut Vec<TextPrimitive>, l: &Label) {
    texts.truncate(1);
    let mut text = texts.pop().map(|t| t.text).unwrap_or_default();
    text.clear();
    let _ = write!(text, "{}", l.robot);
    texts.push(id_label(l, text));
}

/// The deletion of every entity before `ts`, written over `m`'s.
fn replace_all_into(m: &mut SceneUpdate, ts: Timestamp) {
    m.deletions.truncate(1);
    match m.deletions.first_mut() {
        Some(d) => d.timestamp = Some(ts),
        None => m.deletions.extend(replace_all(ts, Vec::new()).deletions),
    }
}

/// A topic of one entity per item (a robot), `<kind>/<i>`, each drawn by `draw`, replacing
/// the topic's last ones.
fn per_robot<T>(
    kind: &str,
    items: impl IntoIterator<Item = T>,
    ts: Timestamp,
    mut draw: impl FnMut(&mut SceneEntity, T),
) -> SceneUpdate {
    let entities = items
        .into_iter()
        .enumerate()
        .map(|(i, item)| {
            let mut e = entity(format!("{kind}/{i}"), ts);
            draw(&mut e, item);
            e
        })
        .collect();
    replace_all(ts, entities)
}

/// `/robots/sensing`: each robot's sensing range and lines to what it senses.
pub fn sensing(info: &WorldInfo, robots: &[RobotFrame], ts: Timestamp) -> SceneUpdate {
    per_robot("sensing", robots, ts, |e, r| {
        let s = &r.sensing;
        let x = s.position;
        let range = circle(x, info.sensing_range, 24, 0.04, rgba(0.3, 0.3, 0.8, 0.25));
        e.lines.push(range);
        let mut seen = Vec::new();
        if let Some(o) = s.obstacle() {
            seen.extend([p3(x.x, x.y, 0.05), p3(o.point.x, o.point.y, 0.05)]);
        }
        for n in s.neighbours() {
            seen.extend([p3(x.x, x.y, 0.05), p3(n.x, n.y, 0.05)]);
        }
        if !seen.is_empty() {
            e.lines.push(line(
                LineType::LineList,
                0.05,
                seen,
                rgba(0.9, 0.4, 0.1, 0.8),
            ));
        }
    })
}

/// `/robots/trails`: the recent path of every robot.
pub fn trails(trails: &[VecDeque<Point2>], ts: Timestamp) -> SceneUpdate {
    per_robot("trail", trails, ts, |e, t| {
        let path = t.iter().map(|p| p3(p.x, p.y, 0.01)).collect();
        e.lines.push(line(
            LineType::LineStrip,
            0.06,
            path,
            rgba(0.2, 0.2, 0.2, 0.6),
        ));
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A world of 100 x 100 with `robots` robots.
    fn world(robots: usize) -> WorldInfo {
        WorldInfo {
            robots,
            ..world_of_two()
        }
    }

    /// Written over the frame before, through labels appearing and going, arrows vanishing
    /// and agents going down, the messages are the ones built from nothing.
    #[test]
    fn markers_and_transforms_written_over_the_last_frame_are_built_anew() {
        let n = 40;
        let info = world(n);
        let (mut m, mut tf) = (SceneUpdate::default(), FrameTransforms::default());
        for k in 0..8u32 {
            let f: Vec<RobotFrame> = (0..n)
                .map(|i| {
                    let mut r = RobotFrame::default();
                    let j = i as u32 + k;
                    r.sensing.position = Point2::new(2.5 * i as f64, f64::from(k) * 0.3);
                    r.mode = j % 4;
                    r.flags = if j.is_multiple_of(5) {
                        FLAG_AGENT_DOWN
                    } else {
                        0
                    };
                    r.velocity = Point2::new(f64::from(j % 3), 0.5);
                    r.command = Point2::new(0.0, f64::from(j % 2));
                    r
                })
                .collect();
            let ts = timestamp(u64::from(k) * 10_000_000);
            markers_into(&mut m, &info, &f, ts);
            assert_eq!(m, markers(&info, &f, ts), "markers of frame {k}");
            transforms_into(&mut tf, &f, ts);
            assert_eq!(tf, transforms(&f, ts), "transforms of frame {k}");
        }
        assert!(m.entities.iter().any(|e| !e.texts.is_empty()));
        assert!(m.entities.iter().any(|e| e.texts.is_empty()));
    }

    fn world_of_two() -> WorldInfo {
        WorldInfo {
            scenario: "t".into(),
            description: None,
            scenario_file: None,
            scenario_text: None,
            bounds: [[0.0, 0.0], [100.0, 100.0]],
            dt: 0.01,
            seed: 1,
            robots: 2,
            radius: 0.5,
            safe_distance: 2.0,
            sensing_range: 4.0,
            rendezvous: [50.0, 50.0],
            reach_radius: 5.0,
            controller: "modified-nsb".into(),
            circulation: "paper".into(),
            obstacles: vec![],
            settings: Default::default(),
        }
    }

    #[test]
    fn bodies_have_their_modes_timeline_colour_and_labels_their_pixel_size() {
        let info = world_of_two();
        let mut f = [RobotFrame::default(); 2];
        f[1].mode = Mode::AvoidRobot as u32;
        f[1].sensing.position = Point2::new(10.0, 0.0);
        let m = markers(&info, &f, timestamp(0));
        let c = m.entities[1].cylinders[0].color.unwrap();
        let [r, g, b] = palette::mode_rgb(Mode::AvoidRobot);
        assert_eq!([c.r, c.g, c.b], [r, g, b].map(|v| f64::from(v) / 255.0));
        let t = &m.entities[1].texts[0];
        assert_eq!(t.text, "1");
        assert!(t.scale_invariant);
        assert_eq!(t.font_size, labels::SMALL_PX);
    }
}
