//! The bare iceoryx2 lockstep floor: the least any lockstep transport over iceoryx2 can cost
//! on this machine, written without the project's contract or transport so that the ratio
//! project / floor shows what the project's own design adds.
//!
//! One server process publishes a round number on one service and rings one event; each of
//! the N agent processes (`world-server floor-agent`, in [`super::floor_agent`]) answers with
//! one sample on a shared answer service and one notification; a round ends when all N
//! answered. Nothing else travels: no world, no per-robot services, no configuration.
//!
//! Each floor run has its own iceoryx2 prefix and root on `/dev/shm` (like the project's runs,
//! but under names of its own), so floors never collide with each other or with a run, and
//! everything is removed when the floor ends.

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use rendezvous_engine::run::summary::{Latency, latency};
use shared_types::services::process_alive;
use std::path::{Path as StdPath, PathBuf};
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The one message of the floor, both ways: a round number (and who answers).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
pub struct Round {
    pub seq: u64,
    pub agent: u64,
}

/// The round number that tells agents to exit.
pub const STOP: u64 = u64::MAX;
/// The round number of an agent's first answer: its ports exist.
pub const HELLO: u64 = 0;

/// How long one round, or the start, may wait for a missing agent before the floor fails.
const ROUND_TIMEOUT: Duration = Duration::from_secs(10);
/// How long stopped agents may take, all together, to exit before they are killed.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// The start of a floor's iceoryx2 root folder name, `rdvfl-<pid hex>-<k>`.
const ROOT_PREFIX: &str = "rdvfl-";
/// The start of a floor's shared-memory object names, `rdvfl_<pid hex>_<k>_...`.
const OBJECT_PREFIX: &str = "rdvfl_";

/// Where one floor run lives: its iceoryx2 prefix (shared-memory names) and root directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FloorId(String);

impl FloorId {
    /// A fresh id, unique per process and call.
    pub fn fresh() -> Self {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let k = NEXT.fetch_add(1, Ordering::Relaxed);
        Self(format!("{:x}-{k}", std::process::id()))
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        let ok =
            !s.is_empty() && s.len() <= 24 && s.chars().all(|c| c.is_ascii_hexdigit() || c == '-');
        ok.then(|| Self(s.to_string()))
            .ok_or_else(|| format!("floor id {s:?} must be 1 to 24 characters of 0-9, a-f, '-'"))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Prefix of every shared-memory object of this floor in `/dev/shm`.
    fn prefix(&self) -> String {
        format!("{OBJECT_PREFIX}{}_", self.0.replace('-', "_"))
    }

    /// The iceoryx2 root (node files, static service configs, event sockets).
    fn root(&self) -> PathBuf {
        shm_dir().join(format!("{ROOT_PREFIX}{}", self.0))
    }

    /// The iceoryx2 configuration: this floor's prefix and root, no dead-node scans (they
    /// cost O(N) per node creation and service open), room for N expired connections.
    pub fn config(&self, agents: usize) -> Result<Config, String> {
        let mut cfg = Config::default();
        cfg.global.prefix =
            FileName::new(self.prefix().as_bytes()).map_err(|e| format!("floor prefix: {e:?}"))?;
        let root = format!("{}/", self.root().display());
        let path = iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| format!("floor root {root}: {e:?}"))?;
        cfg.global.set_root_path(&path);
        cfg.global.node.cleanup_dead_nodes_on_creation = false;
        cfg.global.node.cleanup_dead_nodes_on_destruction = false;
        cfg.global.service.cleanup_dead_nodes_on_open = false;
        cfg.defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = agents + 8;
        Ok(cfg)
    }

    /// Removes the floor's root and shared-memory objects; returns what could not be removed.
    pub fn remove(&self) -> Vec<PathBuf> {
        let _ = std::fs::remove_dir_all(self.root());
        let prefix = self.prefix();
        for e in shm_entries(&prefix) {
            let _ = std::fs::remove_file(&e);
        }
        let mut left = shm_entries(&prefix);
        if self.root().exists() {
            left.push(self.root());
        }
        left
    }
}

/// Removes the floors whose bench process is gone (a bench killed mid-floor): every
/// `rdvfl-<pid>-<k>` root and `rdvfl_<pid>_<k>_*` object with a dead `<pid>` (hex).
pub fn sweep_stale() -> crate::Leftovers {
    let mut ids: Vec<FloorId> = Vec::new();
    for e in shm_entries(ROOT_PREFIX)
        .into_iter()
        .chain(shm_entries(OBJECT_PREFIX))
    {
        let name = e.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if let Some(id) = floor_of(name).filter(|id| !ids.contains(id)) {
            ids.push(id);
        }
    }
    ids.retain(|id| creator(id).is_some_and(|pid| !process_alive(pid)));
    let mut swept = crate::Leftovers::default();
    for id in ids {
        let removed = id.remove().is_empty();
        swept.note(id.0, removed);
    }
    swept
}

/// The floor a `/dev/shm` name belongs to: `rdvfl-<pid>-<k>` or `rdvfl_<pid>_<k>_...`.
fn floor_of(name: &str) -> Option<FloorId> {
    let rest = name
        .strip_prefix(ROOT_PREFIX)
        .or_else(|| name.strip_prefix(OBJECT_PREFIX))?;
    let mut parts = rest.split(['-', '_']);
    let (pid, k) = (parts.next()?, parts.next()?);
    FloorId::parse(&format!("{pid}-{k}")).ok()
}

/// The pid (hex, the id's first part) of the process that made the floor.
fn creator(id: &FloorId) -> Option<u32> {
    u32::from_str_radix(id.0.split('-').next()?, 16).ok()
}

/// `/dev/shm` where it exists (a memory file system on Linux), else the temp dir.
fn shm_dir() -> PathBuf {
    let shm = PathBuf::from("/dev/shm");
    if shm.is_dir() {
        shm
    } else {
        std::env::temp_dir()
    }
}

fn shm_entries(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir(shm_dir())
        .map(|d| {
            d.flatten()
                .filter(|e| {
                    e.file_name()
                        .to_str()
                        .is_some_and(|f| f.starts_with(prefix))
                })
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default()
}

/// A node of floor `id` sized for `agents`, without iceoryx2's signal handling.
pub fn node(id: &FloorId, agents: usize) -> Result<Node<ipc::Service>, String> {
    let cfg = id.config(agents)?;
    NodeBuilder::new()
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("floor node: {e:?}"))
}

/// Names of the floor's two services (each a publish-subscribe and an event service).
pub const ROUND_SERVICE: &str = "floor/round";
pub const ANSWER_SERVICE: &str = "floor/answer";

pub fn service_name(s: &str) -> ServiceName {
    ServiceName::new(s).expect("floor service names are valid")
}

/// What one floor measured.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FloorStats {
    pub agents: usize,
    pub rounds: u64,
    /// From creating the first service until every agent had answered its hello.
    pub start_s: f64,
    /// Round trip per round, microseconds.
    pub round_us: Latency,
    /// From the stop round until every agent was reaped and the floor's files removed.
    pub teardown_s: f64,
}

type Ipc = ipc::Service;

fn fail<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> String {
    move |e| format!("floor {what}: {e:?}")
}

/// The server's side of a floor: its ports and agents.
struct FloorServer {
    round: Publisher<Ipc, Round, ()>,
    ring: Notifier<Ipc>,
    answers: Subscriber<Ipc, Round, ()>,
    answered: Listener<Ipc>,
    children: Vec<Child>,
    seen: Vec<u64>,
    // Ports above are dropped before the node.
    _node: Node<Ipc>,
}

impl FloorServer {
    fn create(id: &FloorId, n: usize) -> Result<Self, String> {
        let node = node(id, n)?;
        let name = service_name(ROUND_SERVICE);
        let round_svc = node
            .service_builder(&name)
            .publish_subscribe::<Round>()
            .max_publishers(1)
            .max_subscribers(n + 2)
            .max_nodes(n + 2)
            .subscriber_max_buffer_size(2)
            .create()
            .map_err(fail("round service"))?;
        let ring_svc = node
            .service_builder(&name)
            .event()
            .max_notifiers(1)
            .max_listeners(n + 2)
            .max_nodes(n + 2)
            .create()
            .map_err(fail("round event"))?;
        let name = service_name(ANSWER_SERVICE);
        let answer_svc = node
            .service_builder(&name)
            .publish_subscribe::<Round>()
            .max_publishers(n + 2)
            .max_subscribers(1)
            .max_nodes(n + 2)
            .subscriber_max_buffer_size(4)
            .create()
            .map_err(fail("answer service"))?;
        let answered_svc = node
            .service_builder(&name)
            .event()
            .max_notifiers(n + 2)
            .max_listeners(1)
            .max_nodes(n + 2)
            .create()
            .map_err(fail("answer event"))?;
        Ok(Self {
            round: round_svc
                .publisher_builder()
                .create()
                .map_err(fail("publisher"))?,
            ring: ring_svc
                .notifier_builder()
                .create()
                .map_err(fail("notifier"))?,
            answers: answer_svc
                .subscriber_builder()
                .buffer_size(4)
                .create()
                .map_err(fail("subscriber"))?,
            answered: answered_svc
                .listener_builder()
                .create()
                .map_err(fail("listener"))?,
            children: Vec::with_capacity(n),
            seen: vec![u64::MAX; n],
            _node: node,
        })
    }

    fn spawn(&mut self, bin: &StdPath, id: &FloorId, n: usize) -> Result<(), String> {
        for i in 0..n {
            let child = std::process::Command::new(bin)
                .args(["floor-agent", "--floor", id.as_str()])
                .args(["--agents", &n.to_string(), "--index", &i.to_string()])
                .stdin(Stdio::null())
                .spawn()
                .map_err(|e| format!("cannot start floor agent {i} ({}): {e}", bin.display()))?;
            self.children.push(child);
        }
        Ok(())
    }

    fn ring(&self, seq: u64) -> Result<(), String> {
        self.round
            .send_copy(Round { seq, agent: 0 })
            .map_err(|e| format!("floor send: {e:?}"))?;
        self.ring
            .notify()
            .map_err(|e| format!("floor notify: {e:?}"))?;
        Ok(())
    }

    /// Waits until every agent answered round `seq`.
    fn wait_all(&mut self, seq: u64) -> Result<(), String> {
        let n = self.seen.len();
        let deadline = Instant::now() + ROUND_TIMEOUT;
        let mut got = self.drain(seq)?;
        while got < n {
            let now = Instant::now();
            if now >= deadline {
                return Err(format!(
                    "floor: {} of {n} agents did not answer round {seq} within {ROUND_TIMEOUT:?}",
                    n - got
                ));
            }
            self.answered
                .timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(100)))
                .map_err(|e| format!("floor wait: {e:?}"))?;
            got += self.drain(seq)?;
        }
        Ok(())
    }

    /// Reads every waiting answer; returns how many are new answers to `seq`.
    fn drain(&mut self, seq: u64) -> Result<usize, String> {
        let mut got = 0;
        while let Some(s) = self
            .answers
            .receive()
            .map_err(|e| format!("floor receive: {e:?}"))?
        {
            if s.seq == seq
                && let Some(last) = self.seen.get_mut(s.agent as usize)
                && *last != seq
            {
                *last = seq;
                got += 1;
            }
        }
        Ok(got)
    }

    /// Tells every agent to stop and reaps them (killing any still running after the grace).
    fn stop(&mut self) {
        let _ = self.ring(STOP);
        let deadline = Instant::now() + STOP_GRACE;
        for c in &mut self.children {
            loop {
                match c.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if Instant::now() >= deadline => {
                        let _ = c.kill();
                        let _ = c.wait();
                        break;
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(1)),
                }
            }
        }
        self.children.clear();
    }
}

impl Drop for FloorServer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Runs one floor: `n` agents of `bin floor-agent`, `rounds` lockstep rounds.
pub fn measure(bin: &StdPath, n: usize, rounds: u64) -> Result<FloorStats, String> {
    let id = FloorId::fresh();
    let result = measure_in(&id, bin, n, rounds);
    let left = id.remove();
    let stats = result?;
    if !left.is_empty() {
        return Err(format!("floor left files behind: {left:?}"));
    }
    Ok(stats)
}

fn measure_in(id: &FloorId, bin: &StdPath, n: usize, rounds: u64) -> Result<FloorStats, String> {
    let started = Instant::now();
    let mut server = FloorServer::create(id, n)?;
    server.spawn(bin, id, n)?;
    server.wait_all(HELLO)?;
    let start_s = started.elapsed().as_secs_f64();
    let mut samples = Vec::with_capacity(rounds as usize);
    for seq in 1..=rounds {
        let t = Instant::now();
        server.ring(seq)?;
        server.wait_all(seq)?;
        samples.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let t = Instant::now();
    drop(server);
    id.remove();
    Ok(FloorStats {
        agents: n,
        rounds,
        start_s,
        round_us: latency(&mut samples),
        teardown_s: t.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shm_names_give_back_their_floor_and_its_creator() {
        let id = FloorId::parse("1f2a-3").unwrap();
        assert_eq!(floor_of("rdvfl-1f2a-3"), Some(id.clone()));
        assert_eq!(floor_of("rdvfl_1f2a_3_iox2_abc.data"), Some(id.clone()));
        assert_eq!(floor_of(&id.prefix()), Some(id.clone()));
        assert_eq!(creator(&id), Some(0x1f2a));
        assert_eq!(floor_of("rdv_run_x"), None);
        assert_eq!(floor_of("rdvfl-zz-1"), None);
    }
}
