//! Why a run's recording failed, as the world server reports it: typed across the crate
//! boundary, each variant with what failed and where (the messages are the ones the run
//! contract's error lines have always shown).

use crate::writer::WriteError;
use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created (in-process runs).
    #[error("cannot record to {}: {cause}", path.display())]
    Create {
        path: PathBuf,
        #[source]
        cause: WriteError,
    },
    /// Writing a frame or finishing the file failed.
    #[error("{cause}")]
    Write {
        path: PathBuf,
        #[source]
        cause: WriteError,
    },
    /// `run.json`, which tells the recorder process about the world, could not be written.
    #[error("cannot write run.json: {cause}")]
    RunInfo {
        path: PathBuf,
        #[source]
        cause: std::io::Error,
    },
    /// The run's iceoryx2 configuration could not be built.
    #[error("{0}")]
    Config(String),
    /// The iceoryx2 side of the frame path (config, node, service, publisher, a loan or a send).
    #[error("{what}: {cause}")]
    Frames { what: &'static str, cause: String },
    /// The recorder executable could not be started.
    #[error("cannot start the recorder ({}): {cause}", bin.display())]
    Spawn {
        bin: PathBuf,
        #[source]
        cause: std::io::Error,
    },
    #[error("the recorder exited during start-up ({0})")]
    ExitedAtStart(ExitStatus),
    #[error("the recorder did not attach within {0:?}")]
    NoAttach(Duration),
}
