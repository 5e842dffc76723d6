//! The scenario file as written (format v1), before validation.

use super::fault_fields::with_fault_fields;
use serde::Deserialize;

pub(super) fn default_dt() -> f64 {
    0.01
}
pub(super) fn default_k_gtg() -> f64 {
    1.0
}
pub(super) fn default_lambda_ob() -> f64 {
    5.0
}
pub(super) fn default_k_fw() -> f64 {
    2.0
}
pub(super) fn default_circulation() -> String {
    "paper".into()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    pub name: String,
    pub description: Option<String>,
    pub world: RawWorld,
    pub robots: RawRobots,
    pub rendezvous: RawRendezvous,
    pub controller: RawController,
    #[serde(default)]
    pub obstacles: Vec<RawObstacle>,
    pub faults: Option<RawFaults>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawWorld {
    pub bounds: [[f64; 2]; 2],
    #[serde(default = "default_dt")]
    pub dt: f64,
    pub duration: f64,
    #[serde(default)]
    pub seed: u64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobots {
    pub radius: f64,
    pub safe_distance: f64,
    pub sensing_range: f64,
    pub max_speed: f64,
    pub positions: Option<Vec<[f64; 2]>>,
    pub random: Option<RawRandom>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRandom {
    pub count: u64,
    pub seed: Option<u64>,
    pub region: [[f64; 2]; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRendezvous {
    pub point: [f64; 2],
    pub reach_radius: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawController {
    pub kind: String,
    #[serde(default = "default_k_gtg")]
    pub k_gtg: f64,
    #[serde(default = "default_lambda_ob")]
    pub lambda_ob: f64,
    #[serde(default = "default_k_fw")]
    pub k_fw: f64,
    #[serde(default = "default_circulation")]
    pub circulation: String,
    /// Barrier gain (`cbf`, the safety filter of `robust-nsb`); default `DEFAULT_GAMMA`.
    pub gamma: Option<f64>,
    /// Barrier distance `D`; default `robots.safe_distance`.
    pub barrier_distance: Option<f64>,
}

/// The shape of an `[[obstacles]]` entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObstacleKind {
    Circle,
    Rectangle,
    Polygon,
}

impl ObstacleKind {
    pub fn name(self) -> &'static str {
        match self {
            ObstacleKind::Circle => "circle",
            ObstacleKind::Rectangle => "rectangle",
            ObstacleKind::Polygon => "polygon",
        }
    }

    /// The fields an obstacle of this kind takes.
    pub fn fields(self) -> &'static [&'static str] {
        match self {
            ObstacleKind::Circle => &["center", "radius"],
            ObstacleKind::Rectangle => &["min", "max", "angle"],
            ObstacleKind::Polygon => &["points"],
        }
    }
}

/// One `[[obstacles]]` entry; which fields it needs depends on `kind`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObstacle {
    pub kind: ObstacleKind,
    pub center: Option<[f64; 2]>,
    pub radius: Option<f64>,
    pub min: Option<[f64; 2]>,
    pub max: Option<[f64; 2]>,
    pub angle: Option<f64>,
    pub points: Option<Vec<[f64; 2]>>,
}

with_fault_fields! {
    /// `[faults]`: defaults for every robot, and `[[faults.robot]]` entries per robot.
    #[derive(Debug, Clone, Default, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct RawFaults {
        pub sensing_range: Option<f64>,
        #[serde(default)]
        pub robot: Vec<RawRobotFaults>,
        /// `[[faults.schedule]]`: windows of extra command drop during the run.
        #[serde(default)]
        pub schedule: Vec<RawScheduledFault>,
    }
}

/// One `[[faults.schedule]]` entry as written: every robot's commands are dropped with
/// probability `drop` for `for_s` simulated seconds from `from_s`, again every `every_s`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScheduledFault {
    pub from_s: Option<f64>,
    pub for_s: f64,
    pub every_s: Option<f64>,
    pub drop: f64,
}

with_fault_fields! {
    #[derive(Debug, Clone, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct RawRobotFaults {
        pub id: u32,
        pub sensing_range: Option<f64>,
    }
}
