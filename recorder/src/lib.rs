//! The recorder: streams the world state, sensing and commands of a run into MCAP.
//!
//! Not built yet. Until then `world-server run` accepts `--record`/`--no-record` and runs
//! without writing a recording (it says so on stderr).

/// Whether this build can write recordings.
pub const AVAILABLE: bool = false;
