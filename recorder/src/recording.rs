//! A run's recording: the MCAP file of a run's topics ([`crate::topics`]), built by a
//! [`TopicStream`] from one frame per tick.
//!
//! Fed either directly (in-process runs) or by the recorder process from iceoryx2.

use crate::info::{RecorderReport, WorldInfo};
use crate::stream::TopicStream;
use crate::topics::{Outlet, Topic};
use crate::writer::{McapSink, WriteError, log_time};
use shared_types::frame::{FrameHeader, RobotFrame};
use std::collections::BTreeMap;
use std::path::Path;

pub use crate::options::RecordOptions;

/// Attachment holding the [`WorldInfo`] as JSON (what `recorder plot` draws).
pub const WORLD_ATTACHMENT: &str = "world.json";

pub use crate::topics::TOPICS;

/// The MCAP file as an [`Outlet`]: each topic's channel id.
struct McapOutlet {
    sink: McapSink,
    channels: [u16; Topic::ALL.len()],
}

impl McapOutlet {
    /// Registers every topic's channel with its schema, in [`Topic::ALL`] order (schemas
    /// shared by several topics are stored once).
    fn register(mut sink: McapSink) -> Result<Self, WriteError> {
        let mut channels = [0; Topic::ALL.len()];
        for t in Topic::ALL {
            let s = t.schema();
            let schema = Some((s.name.as_str(), s.encoding.as_str(), s.data.as_slice()));
            channels[t as usize] = sink.channel(t.name(), schema, t.message_encoding())?;
        }
        Ok(Self { sink, channels })
    }
}

impl Outlet for McapOutlet {
    fn write(&mut self, topic: Topic, log_time: u64, data: &[u8]) -> Result<(), WriteError> {
        self.sink
            .write(self.channels[topic as usize], log_time, data)
    }
}

pub struct Recording {
    out: McapOutlet,
    stream: TopicStream,
}

/// The `rendezvous_run` metadata record: the run's settings and the scenario's key facts.
fn run_metadata(info: &WorldInfo) -> BTreeMap<String, String> {
    let mut meta: BTreeMap<String, String> = info.settings.clone();
    meta.insert("scenario".into(), info.scenario.clone());
    meta.insert("robots".into(), info.robots.to_string());
    meta.insert("dt".into(), info.dt.to_string());
    meta.insert("seed".into(), info.seed.to_string());
    meta.insert("controller".into(), info.controller.clone());
    meta.insert("circulation".into(), info.circulation.clone());
    meta.insert(
        "rendezvous".into(),
        format!("[{}, {}]", info.rendezvous[0], info.rendezvous[1]),
    );
    meta.insert("reach_radius".into(), info.reach_radius.to_string());
    if let Some(f) = &info.scenario_file {
        meta.insert("scenario_file".into(), f.clone());
    }
    meta
}

/// `controllers` (JSON: controller, version, robots), `unreported_robots` (JSON) and
/// `by_controller`, the same in words for people reading the metadata in the app.
pub fn agents_metadata(
    hellos: &[Option<shared_types::wire::AgentHello>],
) -> BTreeMap<String, String> {
    use shared_types::hello::{group, ranges, unreported};
    let groups = group(hellos);
    let silent = unreported(hellos);
    let mut words: Vec<String> = groups
        .iter()
        .map(|g| {
            format!(
                "{} ({}): robots {}",
                g.controller,
                g.version,
                ranges(&g.robots)
            )
        })
        .collect();
    if !silent.is_empty() {
        words.push(format!("said nothing: robots {}", ranges(&silent)));
    }
    let mut m = BTreeMap::new();
    m.insert(
        "controllers".into(),
        serde_json::to_string(&groups).unwrap_or_default(),
    );
    m.insert(
        "unreported_robots".into(),
        serde_json::to_string(&silent).unwrap_or_default(),
    );
    m.insert("by_controller".into(), words.join("; "));
    m
}

impl Recording {
    /// Creates the file, writes the metadata and attachments first (outside any chunk, where
    /// a crash cannot lose them), then registers every channel and writes the static world
    /// in the same chunk, and flushes: every chunk holds messages and is indexed, and even an
    /// immediate crash leaves a readable file.
    pub fn create(path: &Path, info: WorldInfo, opts: RecordOptions) -> Result<Self, WriteError> {
        let mut sink = McapSink::create(path, opts.existing)?;
        sink.metadata("rendezvous_run", run_metadata(&info))?;
        if let Some(text) = &info.scenario_text {
            sink.attach("scenario.toml", "application/toml", text.as_bytes())?;
        }
        let world = serde_json::to_vec(&info)
            .map_err(|e| WriteError::Io(std::io::Error::other(e.to_string())))?;
        sink.attach(WORLD_ATTACHMENT, "application/json", &world)?;
        let mut me = Self {
            out: McapOutlet::register(sink)?,
            stream: TopicStream::new(info, &opts),
        };
        me.stream.static_world(&mut me.out)?;
        me.out.sink.flush()?;
        Ok(me)
    }

    /// Writes the `rendezvous_agents` metadata record: the controllers as the agents said
    /// them when they joined (known only once they have, after the file was created), and
    /// the robots whose agent said nothing.
    pub fn note_agents(
        &mut self,
        hellos: &[Option<shared_types::wire::AgentHello>],
    ) -> Result<(), WriteError> {
        self.out
            .sink
            .metadata("rendezvous_agents", agents_metadata(hellos))
    }

    /// Records one tick. Frames must come in tick order; a gap counts as dropped frames.
    pub fn frame(&mut self, h: &FrameHeader, robots: &[RobotFrame]) -> Result<(), WriteError> {
        match self.stream.frame(h, robots, &mut self.out)? {
            Some(t) => self.out.sink.maybe_flush(t - log_time(0.0)),
            None => Ok(()),
        }
    }

    /// Counts frames lost before they reached the recorder (for example, overwritten in a
    /// full buffer) that the tick sequence cannot show.
    pub fn add_dropped(&mut self, n: u64) {
        self.stream.add_dropped(n);
    }

    /// The file being written (renamed to its target by [`finish`](Self::finish)).
    pub fn part(&self) -> &Path {
        self.out.sink.part()
    }

    /// Writes the summary and indexes, gives the file its name, and writes the layout framed
    /// on where the robots went beside it.
    pub fn finish(self) -> Result<RecorderReport, WriteError> {
        let (frames, dropped) = self.stream.counts();
        let messages = self.out.sink.messages;
        let info = self.stream.info();
        let view = crate::layout::View {
            bounds: info.bounds,
            frame: crate::layout::framing(
                self.stream.extent(),
                info.rendezvous,
                info.reach_radius,
                info.bounds,
            ),
            robots: info.robots,
        };
        let (path, bytes) = self.out.sink.finish()?;
        crate::layout::write_beside(&path, &view)?;
        Ok(RecorderReport {
            path: path.display().to_string(),
            frames,
            dropped,
            messages,
            bytes,
            died: false,
            failed_exit: None,
        })
    }
}
