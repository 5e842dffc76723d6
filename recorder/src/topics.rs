//! The topics of a run, with their schemas and message encodings: one table for the MCAP
//! file and for the live WebSocket view, so both carry the same channels and the same bytes.

use crate::json;
use crate::writer::WriteError;
use foxglove::Encode;
use foxglove::messages::{FrameTransforms, Log, SceneUpdate};

/// One of the run's topics; the order is the order their channels are registered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topic {
    World,
    Tf,
    Markers,
    Sensing,
    Trails,
    State,
    Metrics,
    Events,
    /// The events so far in one message, for a seek (see `recent.rs`).
    RecentEvents,
}

impl Topic {
    pub const ALL: [Topic; 9] = [
        Topic::World,
        Topic::Tf,
        Topic::Markers,
        Topic::Sensing,
        Topic::Trails,
        Topic::State,
        Topic::Metrics,
        Topic::Events,
        Topic::RecentEvents,
    ];

    /// The channel's topic name.
    pub fn name(self) -> &'static str {
        TOPICS[self as usize]
    }

    /// How its messages are encoded: `protobuf` (Foxglove schemas) or `json`.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Topic::State | Topic::Metrics | Topic::RecentEvents => "json",
            _ => "protobuf",
        }
    }

    /// The schema its channel advertises.
    pub fn schema(self) -> TopicSchema {
        match self {
            Topic::World | Topic::Markers | Topic::Sensing | Topic::Trails => {
                schema_of::<SceneUpdate>()
            }
            Topic::Tf => schema_of::<FrameTransforms>(),
            Topic::Events => schema_of::<Log>(),
            Topic::State => json_schema("rendezvous.RobotsState", json::state_schema()),
            Topic::Metrics => json_schema("rendezvous.Metrics", json::metrics_schema()),
            Topic::RecentEvents => {
                json_schema("rendezvous.RecentEvents", json::recent_events_schema())
            }
        }
    }
}

/// The topic names, in [`Topic::ALL`] order.
pub const TOPICS: [&str; 9] = [
    "/world/static",
    "/tf",
    "/robots/markers",
    "/robots/sensing",
    "/robots/trails",
    "/robots/state",
    "/metrics",
    "/events",
    "/events/recent",
];

/// A channel's schema: its name, encoding (`protobuf` or `jsonschema`) and definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSchema {
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

fn schema_of<T: Encode>() -> TopicSchema {
    let s = T::get_schema().expect("foxglove messages have schemas");
    TopicSchema {
        name: s.name,
        encoding: s.encoding,
        data: s.data.into_owned(),
    }
}

fn json_schema(name: &str, schema: serde_json::Value) -> TopicSchema {
    TopicSchema {
        name: name.into(),
        encoding: "jsonschema".into(),
        data: schema.to_string().into_bytes(),
    }
}

/// Where encoded messages go: the MCAP file or the live server.
pub trait Outlet {
    /// Whether anybody takes `topic` now; messages nobody takes need not be built.
    fn wants(&self, _topic: Topic) -> bool {
        true
    }

    /// Takes one encoded message of `topic`, stamped `log_time` (ns).
    fn write(&mut self, topic: Topic, log_time: u64, data: &[u8]) -> Result<(), WriteError>;
}
