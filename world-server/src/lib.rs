//! `world-server`'s command line: clap's arguments, their resolution into a run plan, the
//! commands, the progress bar and the end table. The engine (`rendezvous_engine`) runs
//! scenarios; the lab (`rendezvous_lab`) holds the experiments; this crate only wires the
//! command line to them. See ARCHITECTURE.md.

pub mod cli;
