//! `world-server bench`: lockstep tick time over Zenoh, with the agents on loopback TCP and
//! across a veth pair between two network namespaces (`perf_veth`), next to the same run
//! over iceoryx2 measured in the same invocation. Without the cargo feature `zenoh` the
//! rows are left out and the table says so.

use super::{BenchSpec, swarm};
use crate::netns::NetnsPair;
use rendezvous_engine::run::summary::Latency;
use serde::Serialize;
use std::fmt::Write as _;

/// One size: iceoryx2, Zenoh on loopback, and Zenoh across the veth pair.
#[derive(Debug, Clone, Serialize)]
pub struct ZenohRow {
    pub agents: usize,
    pub zenoh_us: Latency,
    pub iceoryx2_us: Latency,
    /// zenoh p50 / iceoryx2 p50, and the same for p99.
    pub ratio_p50: f64,
    pub ratio_p99: f64,
    /// Zenoh with the server and its agents in two network namespaces joined by a veth
    /// pair (`perf_veth`); `None` where namespaces cannot be made (the report says why).
    pub veth_us: Option<Latency>,
    /// veth p50 / iceoryx2 p50, and the same for p99.
    pub veth_ratio_p50: Option<f64>,
    pub veth_ratio_p99: Option<f64>,
}

/// The Zenoh section: its rows, and why the veth column is empty when it is.
#[derive(Debug, Clone, Default)]
pub struct ZenohSection {
    pub rows: Vec<ZenohRow>,
    pub veth_note: Option<String>,
}

/// The sizes measured: 16 and 64 agents when the spec has them, else its largest (quick).
fn sizes(spec: &BenchSpec) -> Vec<usize> {
    let wanted: Vec<usize> = spec
        .agents
        .iter()
        .copied()
        .filter(|n| [16, 64].contains(n))
        .collect();
    if wanted.is_empty() {
        spec.agents.iter().copied().max().into_iter().collect()
    } else {
        wanted
    }
}

/// The namespaces of the veth column, or why there are none.
fn veth_pair(spec: &BenchSpec) -> Result<NetnsPair, String> {
    if !spec.veth {
        return Err("left out (--no-veth)".into());
    }
    NetnsPair::create()
}

/// The rows, or none in a build without Zenoh. A veth run that fails empties the column
/// with a note (the other rows stand); a digest that differs fails the bench.
pub fn rows(spec: &BenchSpec, say: &dyn Fn(String)) -> Result<ZenohSection, String> {
    if !rendezvous_engine::transport::zenoh::AVAILABLE {
        return Ok(ZenohSection::default());
    }
    let mut pair = veth_pair(spec);
    let mut rows = Vec::new();
    for n in sizes(spec) {
        let seconds = spec.lockstep_ticks as f64 * 0.01;
        say(format!("lockstep over zenoh, {n} agents: iceoryx2"));
        let iox = measure(spec, n, seconds, false)?;
        say(format!("lockstep over zenoh, {n} agents: zenoh"));
        let zen = measure(spec, n, seconds, true)?;
        let veth = veth_run(spec, &mut pair, n, seconds, say);
        same_trajectory(n, &iox, [Some(&zen), veth.as_ref()])?;
        rows.push(row(n, iox.tick_us, zen.tick_us, veth.map(|v| v.tick_us)));
    }
    Ok(ZenohSection {
        rows,
        veth_note: pair.err(),
    })
}

/// The veth run at `n` agents while the pair stands; a failure replaces the pair by its
/// reason, so later sizes skip it and the table says why.
fn veth_run(
    spec: &BenchSpec,
    pair: &mut Result<NetnsPair, String>,
    n: usize,
    seconds: f64,
    say: &dyn Fn(String),
) -> Option<Measured> {
    let p = pair.as_ref().ok()?;
    say(format!(
        "lockstep over zenoh, {n} agents: across a veth pair"
    ));
    match super::veth::measure(spec, p, n, seconds) {
        Ok(m) => Some(m),
        Err(e) => {
            say(format!("veth pair: {e}"));
            *pair = Err(format!("the run at {n} agents failed: {e}"));
            None
        }
    }
}

fn row(n: usize, iox: Latency, zen: Latency, veth: Option<Latency>) -> ZenohRow {
    let ratio = |a: f64, b: f64| a / b.max(1e-9);
    ZenohRow {
        agents: n,
        ratio_p50: ratio(zen.p50, iox.p50),
        ratio_p99: ratio(zen.p99, iox.p99),
        veth_ratio_p50: veth.as_ref().map(|v| ratio(v.p50, iox.p50)),
        veth_ratio_p99: veth.as_ref().map(|v| ratio(v.p99, iox.p99)),
        veth_us: veth,
        zenoh_us: zen,
        iceoryx2_us: iox,
    }
}

/// A measured run: its tick latency and its trajectory digest (the same on every transport).
pub struct Measured {
    pub tick_us: Latency,
    pub digest: String,
}

/// Refuses a row whose runs moved the robots differently: latencies of runs that did not
/// compute the same trajectory would compare different work.
fn same_trajectory(n: usize, iox: &Measured, others: [Option<&Measured>; 2]) -> Result<(), String> {
    for (what, m) in ["zenoh loopback", "zenoh across the veth pair"]
        .iter()
        .zip(others)
    {
        if let Some(m) = m.filter(|m| m.digest != iox.digest) {
            return Err(format!(
                "bench, {n} agents: {what} gave digest {}, iceoryx2 {}",
                m.digest, iox.digest
            ));
        }
    }
    Ok(())
}

/// The tick latency and digest of a lockstep process run of `n` agents, over Zenoh or
/// iceoryx2.
fn measure(spec: &BenchSpec, n: usize, seconds: f64, zenoh: bool) -> Result<Measured, String> {
    use rendezvous_engine::run::{Agents, RunPlan, Silent, run};
    use rendezvous_engine::transport::{ProcessOptions, ZenohOptions, zenoh as z};
    use shared_types::services::RunId;
    use std::time::Duration;
    let mut p = ProcessOptions::new(RunId::fresh(), spec.agent_bin.clone(), n);
    p.tick_timeout = Duration::from_secs(5);
    p.join_timeout = Duration::from_secs(30) + Duration::from_millis(100) * n as u32;
    let agents = if zenoh {
        let listen = z::free_loopback_endpoint()?;
        Agents::zenoh(ZenohOptions {
            process: p,
            connect: listen.clone(),
            listen,
            security: Default::default(),
            external: false,
        })
    } else {
        Agents::process(p)
    };
    let plan = RunPlan {
        agents,
        ..RunPlan::in_process(swarm(n, seconds, 1)?)
    };
    let s = run(&plan, &mut Silent).map_err(|e| e.to_string())?;
    if s.missed_commands > 0 {
        return Err(format!(
            "bench over {}: {} missed commands",
            if zenoh { "zenoh" } else { "iceoryx2" },
            s.missed_commands
        ));
    }
    Ok(Measured {
        tick_us: s.tick_latency_us,
        digest: s.trajectory_digest,
    })
}

/// The table's Zenoh section.
pub fn table(rows: &[ZenohRow], veth_note: Option<&str>) -> String {
    let mut s = String::new();
    if !rendezvous_engine::transport::zenoh::AVAILABLE {
        s.push_str("\nlockstep over zenoh: not measured (this build has no Zenoh; rebuild with --features world-server/zenoh)\n");
        return s;
    }
    let _ = writeln!(
        s,
        "\n| lockstep, agents over zenoh | loopback p50 / p99 | veth pair p50 / p99 | iceoryx2 p50 / p99 | loopback / iceoryx2 p50 / p99 | veth / iceoryx2 p50 / p99 |\n|---|---|---|---|---|---|"
    );
    for r in rows {
        let (veth, veth_ratio) = match (&r.veth_us, r.veth_ratio_p50, r.veth_ratio_p99) {
            (Some(v), Some(a), Some(b)) => (
                format!("{:.0} / {:.0} us", v.p50, v.p99),
                format!("{a:.2} / {b:.2}"),
            ),
            _ => ("-".to_string(), "-".to_string()),
        };
        let _ = writeln!(
            s,
            "| {} | {:.0} / {:.0} us | {veth} | {:.0} / {:.0} us | {:.2} / {:.2} | {veth_ratio} |",
            r.agents,
            r.zenoh_us.p50,
            r.zenoh_us.p99,
            r.iceoryx2_us.p50,
            r.iceoryx2_us.p99,
            r.ratio_p50,
            r.ratio_p99
        );
    }
    if let Some(why) = veth_note {
        let _ = writeln!(s, "\nveth pair: not measured: {why}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(digest: &str) -> Measured {
        Measured {
            tick_us: Latency {
                p50: 1.0,
                p99: 2.0,
                max: 3.0,
            },
            digest: digest.into(),
        }
    }

    #[test]
    fn a_row_whose_transports_moved_the_robots_differently_is_refused() {
        let (a, b) = (m("fnv1a64:aa"), m("fnv1a64:bb"));
        assert!(same_trajectory(16, &a, [Some(&m("fnv1a64:aa")), None]).is_ok());
        let e = same_trajectory(16, &a, [Some(&a), Some(&b)]).unwrap_err();
        assert!(e.contains("veth") && e.contains("fnv1a64:bb"), "{e}");
        let e = same_trajectory(64, &a, [Some(&b), None]).unwrap_err();
        assert!(e.contains("loopback") && e.contains("64 agents"), "{e}");
    }
}
