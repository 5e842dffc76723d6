//! Scenario files (format v1, docs/scenario-format.md): parsing, validation, overrides.
//!
//! A scenario that cannot be run is refused before anything starts, with an error that
//! names the file, line, column and field. Nothing here panics on any input.

mod error;
pub(crate) mod fault_fields;
mod fault_kinds;
mod fault_schedule;
mod fault_spec;
mod placement;
pub mod raw;
mod spacing;
mod validate;
mod value;

pub use error::ScenarioError;
pub use fault_kinds::{DelayDistribution, LossChain, OnCommandLoss, Reorder};
pub use fault_schedule::{FaultSchedule, ScheduledDrop};
pub use fault_spec::FaultSpec;
pub use placement::MAX_TRIES_PER_ROBOT;
pub use raw::RawScenario;
pub use value::{NotWritable, to_toml};

use crate::geometry::ObstacleSpec;
use error::Locator;
use shared_types::{AgentConfig, Circulation, ControllerKind, ControllerParams, Point2};
use std::path::{Path, PathBuf};

/// The most robots one run may have.
pub const MAX_ROBOTS: usize = 100_000;

/// The largest scenario file read. The largest real one (100,000 listed positions) is about
/// 3 MB; anything past this is refused before it is read whole.
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// Robot body and sensing, shared by all robots of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotSpec {
    pub radius: f64,
    pub safe_distance: f64,
    pub sensing_range: f64,
    pub max_speed: f64,
}

/// A validated scenario: everything a run needs, with random placement already drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: Option<String>,
    /// The file it came from.
    pub source: PathBuf,
    pub bounds: [Point2; 2],
    pub dt: f64,
    pub duration: f64,
    pub seed: u64,
    pub robot: RobotSpec,
    pub positions: Vec<Point2>,
    pub rendezvous: Point2,
    pub reach_radius: f64,
    /// Gains and kind; `safe_distance` and `max_speed` copied from `robot`.
    pub controller: ControllerParams,
    pub obstacles: Vec<ObstacleSpec>,
    /// Faults of every robot (all default when the scenario has none).
    pub faults: Vec<FaultSpec>,
    /// The `[faults]` defaults, as given (for the summary and the recording).
    pub fault_defaults: FaultSpec,
    /// `[[faults.schedule]]`: faults that change during the run, by tick.
    pub fault_schedule: FaultSchedule,
}

fault_fields::with_fault_fields! {
    /// Command-line values that replace the file's (validated the same way): `run`'s flags
    /// as they are parsed. Each fault flag replaces that fault for every robot.
    #[derive(clap::Args, Debug, Clone, Default, PartialEq)]
    pub struct Overrides {
        /// Controller, replacing the scenario's `[controller].kind`.
        #[arg(long, value_parser = controller_kind())]
        pub controller: Option<ControllerKind>,
        /// Follow-wall direction rule of modified-nsb, replacing `[controller].circulation`.
        #[arg(long, value_parser = circulation())]
        pub circulation: Option<Circulation>,
        /// Barrier gain gamma (1/s) of cbf and of robust-nsb's safety filter, replacing
        /// `[controller].gamma`.
        #[arg(long, allow_negative_numbers = true)]
        pub gamma: Option<f64>,
        /// Barrier distance D of cbf and of robust-nsb's safety filter, replacing
        /// `[controller].barrier_distance` (default: the safe distance d).
        #[arg(long, allow_negative_numbers = true)]
        pub barrier_distance: Option<f64>,
        /// Simulated seconds, replacing `[world].duration`.
        #[arg(long, allow_negative_numbers = true)]
        pub duration: Option<f64>,
        /// Master seed, replacing `[world].seed`.
        #[arg(long, allow_negative_numbers = true, value_parser = seed)]
        pub seed: Option<u64>,
        /// Sensing range of every robot, replacing `robots.sensing_range`.
        #[arg(long)]
        pub sensing_range: Option<f64>,
    }
    #[arg(long)]
}

/// `--seed`: a whole number from 0 up. A negative one is told so in plain words (clap
/// alone takes `-5` for a flag and suggests `-- -5`).
fn seed(s: &str) -> Result<u64, String> {
    s.parse::<u64>()
        .map_err(|_| format!("the seed must be a whole number from 0 to {}", u64::MAX))
}

/// `--controller`: one of the controller names.
fn controller_kind() -> impl clap::builder::TypedValueParser<Value = ControllerKind> {
    use clap::builder::{PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(ControllerKind::ALL.map(ControllerKind::name))
        .map(|s| ControllerKind::from_name(&s).expect("a listed name"))
}

/// `--circulation`: one of the rule names.
fn circulation() -> impl clap::builder::TypedValueParser<Value = Circulation> {
    use clap::builder::{PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Circulation::ALL.map(Circulation::name))
        .map(|s| Circulation::from_name(&s).expect("a listed name"))
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Scenario, ScenarioError> {
        let text = read_bounded(path).map_err(|message| ScenarioError {
            file: path.to_path_buf(),
            line: None,
            column: None,
            field: String::new(),
            message,
        })?;
        Self::parse(&text, path, overrides)
    }

    /// Parses and validates scenario text; `path` is only used in messages.
    pub fn parse(
        text: &str,
        path: &Path,
        overrides: &Overrides,
    ) -> Result<Scenario, ScenarioError> {
        let doc = match toml_edit::Document::parse(text.to_string()) {
            Ok(d) => d,
            Err(e) => {
                let loc = Locator {
                    file: path,
                    text,
                    doc: None,
                };
                let message = e.message().trim().to_string();
                return Err(loc.at_span(
                    e.span(),
                    String::new(),
                    format!("not valid TOML: {message}"),
                ));
            }
        };
        let loc = Locator {
            file: path,
            text,
            doc: Some(&doc),
        };
        let raw: raw::RawScenario = toml_edit::de::from_document(doc.clone()).map_err(|e| {
            let field = e.span().map(|s| loc.field_at(s.start)).unwrap_or_default();
            let message = e.message().trim().to_string();
            // serde names a missing field only in its message; point at the enclosing table.
            let field = match missing_field(&message) {
                Some(m) if field.is_empty() => m.to_string(),
                Some(m) => format!("{field}.{m}"),
                None => field,
            };
            loc.at_span(e.span(), field, message)
        })?;
        validate::validate(raw, &loc, overrides)
    }

    /// Ticks to integrate: `duration / dt`, rounded.
    pub fn ticks(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }

    pub fn robot_count(&self) -> usize {
        self.positions.len()
    }

    /// What each agent is told at start: its id, the rendezvous point, the control law.
    pub fn agent_configs(&self) -> Vec<AgentConfig> {
        (0..self.positions.len() as u32)
            .map(|robot_id| AgentConfig {
                robot_id,
                _reserved: 0,
                goal: self.rendezvous,
                params: self.controller,
            })
            .collect()
    }
}

/// The text of a scenario file: a regular file (not a device, a pipe or a folder, which
/// could be read without end) of at most [`MAX_SCENARIO_BYTES`], checked before it is read
/// and again while reading (a file that grows meanwhile is cut off at the bound and refused).
fn read_bounded(path: &Path) -> Result<String, String> {
    use std::io::Read as _;
    let cannot = |e: std::io::Error| format!("cannot read the scenario file: {e}");
    // Looked at before opening (opening a named pipe waits for a writer) and after.
    let not_regular = |m: &std::fs::Metadata| {
        format!(
            "not a regular file ({}): a scenario is a TOML file",
            file_kind(&m.file_type())
        )
    };
    let before = std::fs::metadata(path).map_err(cannot)?;
    if !before.is_file() {
        return Err(not_regular(&before));
    }
    let file = std::fs::File::open(path).map_err(cannot)?;
    let meta = file.metadata().map_err(cannot)?;
    if !meta.is_file() {
        return Err(not_regular(&meta));
    }
    let too_big = |n: u64| {
        format!("the file is {n} bytes, more than a scenario may be ({MAX_SCENARIO_BYTES} bytes)")
    };
    if meta.len() > MAX_SCENARIO_BYTES {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_SCENARIO_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_SCENARIO_BYTES {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read the scenario file: not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// What a file that is not a regular file is, for the error.
pub(crate) fn file_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
    if t.is_dir() {
        "a folder"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a named pipe"
    } else if t.is_socket() {
        "a socket"
    } else {
        "an unknown kind of file"
    }
}

fn missing_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("missing field `")?;
    rest.split('`').next()
}
