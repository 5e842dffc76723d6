//! Experiments built on runs: seeded benchmark maps and their families, the map and family
//! benchmarks, parameter sweeps and the performance bench.

pub mod benchmark;
pub mod families;
pub mod family_bench;
pub(crate) mod floor;
pub(crate) mod floor_agent;
pub(crate) mod maps;
pub mod netns;
pub(crate) mod perf;
pub(crate) mod perf_veth;
pub(crate) mod perf_zenoh;
pub(crate) mod pool;
pub(crate) mod shard;
pub(crate) mod sweep;
pub(crate) mod sweep_axes;
pub(crate) mod sweep_plots;

/// What a sweep of stale leftovers did: the names removed, and those it could not remove.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Swept {
    pub removed: Vec<String>,
    pub kept: Vec<String>,
}

impl Swept {
    /// Notes `name` as removed, or as kept when its removal failed.
    fn note(&mut self, name: String, removed: bool) {
        if removed {
            self.removed.push(name);
        } else {
            self.kept.push(name);
        }
    }
}
