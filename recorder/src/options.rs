//! What the recorder is asked to write: topic rates and what to do with a taken file name.
//! Both outlets (the MCAP file and the live view) read it.

use crate::writer::Existing;

/// Topic rates, in simulated Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordOptions {
    /// `/tf`, `/robots/markers`, `/robots/state`, `/metrics`.
    pub rate_hz: f64,
    pub sensing_hz: f64,
    pub trail_hz: f64,
    /// How often a trail takes a point, and how much history it shows.
    pub trail_sample_hz: f64,
    pub trail_seconds: f64,
    /// What to do when the file's name is taken.
    pub existing: Existing,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            rate_hz: 20.0,
            sensing_hz: 5.0,
            trail_hz: 2.0,
            trail_sample_hz: 5.0,
            trail_seconds: 60.0,
            existing: Existing::Refuse,
        }
    }
}
