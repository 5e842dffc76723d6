//! The recorder: turns a run's frames into an MCAP file that Foxglove and Lichtblick open,
//! salvages recordings that were killed, and plots runs.
//!
//! [`topics`] names the channels and their schemas, [`stream`] decides what is written when,
//! [`scene`] and [`json`] build the messages, [`recording`] writes them to a file,
//! [`writer`] keeps the file readable whatever happens, [`handoff`] writes an in-process
//! run's recording on a thread of its own, [`live`] feeds a recording from a
//! running world server over iceoryx2, [`ws`] serves a run live to Foxglove over WebSocket,
//! [`salvage`] and [`plot`] work on finished files, which [`read`] and [`unpack`] read without
//! trusting them.

pub mod check;
pub mod describe;
pub mod error;
pub mod handoff;
pub mod info;
pub mod json;
pub mod labels;
pub mod layout;
pub mod live;
pub mod options;
pub mod palette;
pub mod plot;
pub mod read;
pub mod recent;
pub mod recording;
pub mod salvage;
pub mod scene;
pub mod state;
pub mod stream;
pub mod topics;
pub mod triangulate;
pub mod unpack;
pub mod writer;
pub mod ws;
pub mod ws_shim;

pub use error::RecordError;
pub use info::{ObstacleInfo, RecorderReport, WorldInfo};
pub use options::RecordOptions;
pub use recording::Recording;
pub use writer::Existing;
