//! The lab: experiments built on the engine's runs. Each lives in a folder of its own:
//! [`maps`] (seeded benchmark maps and their families), [`benchmark`] (controllers compared
//! on a folder of maps or on map families), [`sweep`] (fault and parameter sweeps, their
//! axes, plots and shards), [`perf`] (`world-server bench`: the engine against a bare
//! iceoryx2 floor, and the Zenoh rows), [`study`] (`world-server study robustness`: each
//! controller over sensing delay x command loss, resumable), [`soak`] (`world-server soak`:
//! one long realtime run under repeated faults, checked for leaks and losses). [`plots`] draws the heatmaps
//! the study (and sweeps) share; [`csv`] writes their CSV files; [`netns`] makes
//! network-namespace pairs (the bench's veth row and the Zenoh tests); [`pool`] runs work
//! items on a few threads.
//!
//! Layout, top to bottom (a module uses only those below it; `tests/tests/layers.rs` checks
//! it): `soak` > `perf`, `study` > `sweep` > `benchmark` > `csv`, `maps`, `netns`, `plots`,
//! `pool`.

pub mod benchmark;
pub mod csv;
pub mod maps;
pub mod netns;
pub mod perf;
pub mod plots;
pub mod pool;
pub mod soak;
pub mod study;
pub mod sweep;

/// What a clean-up of a killed bench's leftovers did: the names removed, and those it could not remove.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Leftovers {
    pub removed: Vec<String>,
    pub kept: Vec<String>,
}

impl Leftovers {
    /// Notes `name` as removed, or as kept when its removal failed.
    fn note(&mut self, name: String, removed: bool) {
        if removed {
            self.removed.push(name);
        } else {
            self.kept.push(name);
        }
    }
}
