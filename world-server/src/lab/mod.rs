//! Experiments built on runs: seeded benchmark maps and their families, the map and family
//! benchmarks, parameter sweeps and the performance bench.

pub mod benchmark;
pub mod families;
pub mod family_bench;
pub(crate) mod maps;
pub(crate) mod perf;
pub(crate) mod perf_zenoh;
pub(crate) mod pool;
pub(crate) mod sweep;
