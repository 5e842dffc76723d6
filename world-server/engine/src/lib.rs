//! The rendezvous engine: everything a run needs. It reads and validates scenarios, steps the
//! deterministic world, talks to the agents through one seam, turns a resolved plan into a
//! run and records it. The lab (`rendezvous-lab`) and the `world-server` command line are
//! built on it; nothing here knows about them. See ARCHITECTURE.md.
//!
//! Layout, top to bottom (a module uses only those below it; `tests/tests/layers.rs` checks
//! it): [`run`] turns a resolved plan into a run (observers, pacing, summary); [`record`] says
//! what the recorder is told; [`sim`] is the tick pipeline (world, grid, sensing, faults,
//! metrics, digest, settling, classify); [`transport`] is the seam to the agents and their
//! run directory; [`scenario`] reads and validates files; [`geometry`] (obstacles) and
//! [`rng`] (the seeded generator) are the value types everything shares; [`workers`] are
//! the threads a run spreads its per-robot work over.

pub mod geometry;
pub mod record;
pub mod rng;
pub mod run;
pub mod scenario;
pub mod sim;
pub mod transport;
pub mod workers;
