//! Two network namespaces joined by a veth pair: a real network stack between a server and
//! its agents on one machine (TCP through two kernels' worth of routing, no loopback, no
//! shared memory). `bench` measures Zenoh across it; the tests run agents across it.
//!
//! Made with `ip` (iproute2), which needs root. Names carry the creating process's pid
//! (`rdvn-<pid>-<k><a|b>`) so `world-server clean` can remove pairs whose creator died.
//! Addresses repeat between pairs on purpose: each pair is its own isolated network.

use shared_types::services::process_alive;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};

/// Every namespace of ours starts with this.
const NAME_PREFIX: &str = "rdvn-";
/// The server's end of the pair.
pub const SERVER_IP: &str = "10.77.0.1";
/// The agents' end of the pair.
pub const AGENTS_IP: &str = "10.77.0.2";

/// A pair of namespaces, `server` and `agents`, one veth end in each; deleted on drop.
#[derive(Debug)]
pub struct NetnsPair {
    pub server: String,
    pub agents: String,
}

impl NetnsPair {
    /// Creates both namespaces and the veth pair between them, or says why it cannot (not
    /// root, no `ip`); whatever was made before a failure is removed again.
    pub fn create() -> Result<Self, String> {
        static NEXT: AtomicU32 = AtomicU32::new(0);
        let (pid, k) = (std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed));
        let pair = Self {
            server: format!("{NAME_PREFIX}{pid}-{k}a"),
            agents: format!("{NAME_PREFIX}{pid}-{k}b"),
        };
        let (va, vb) = veth_names(pid, k);
        pair.set_up(&va, &vb)
            .map_err(|e| format!("cannot make network namespaces (`ip netns`, as root): {e}"))?;
        Ok(pair)
    }

    fn set_up(&self, va: &str, vb: &str) -> Result<(), String> {
        ip(&["netns", "add", &self.server])?;
        ip(&["netns", "add", &self.agents])?;
        ip(&[
            "link",
            "add",
            va,
            "netns",
            &self.server,
            "type",
            "veth",
            "peer",
            "name",
            vb,
            "netns",
            &self.agents,
        ])?;
        for (ns, dev, addr) in [(&self.server, va, SERVER_IP), (&self.agents, vb, AGENTS_IP)] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(())
    }

    /// The words that run a program inside namespace `ns`: `ip netns exec <ns>`.
    pub fn exec(ns: &str) -> [String; 4] {
        ["ip", "netns", "exec", ns].map(str::to_string)
    }
}

impl Drop for NetnsPair {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth pair, and with it the pair.
        let _ = ip(&["netns", "del", &self.server]);
        let _ = ip(&["netns", "del", &self.agents]);
    }
}

/// The pair's interface names, `rv<pid>-<k>a` and `...b`: unique on the host (so a kernel
/// that makes the pair before moving it cannot meet a name taken) and at most 15 bytes,
/// the kernel's limit, for any pid Linux hands out (up to 2^22) and k < 10,000.
fn veth_names(pid: u32, k: u32) -> (String, String) {
    (format!("rv{pid}-{k}a"), format!("rv{pid}-{k}b"))
}

/// `ip ARGS`, its error output on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let o = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if o.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        ))
    }
}

/// The pid in one of our namespace names, `rdvn-<pid>-...`.
fn creator(name: &str) -> Option<u32> {
    name.strip_prefix(NAME_PREFIX)?
        .split('-')
        .next()?
        .parse()
        .ok()
}

/// Removes our namespaces whose creating process is gone (a bench or test killed before
/// its drop ran); those it cannot remove (not root) are listed as kept.
pub fn sweep_stale() -> crate::Leftovers {
    let mut swept = crate::Leftovers::default();
    let Ok(listed) = Command::new("ip").args(["netns", "list"]).output() else {
        return swept;
    };
    for line in String::from_utf8_lossy(&listed.stdout).lines() {
        // `ip netns list` prints `name` or `name (id: N)`.
        let name = line.split_whitespace().next().unwrap_or("");
        if creator(name).is_some_and(|pid| !process_alive(pid)) {
            let removed = ip(&["netns", "del", name]).is_ok();
            swept.note(name.to_string(), removed);
        }
    }
    swept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_give_back_their_creator() {
        assert_eq!(creator("rdvn-4242-0a"), Some(4242));
        assert_eq!(creator("rdvn-4242-13b"), Some(4242));
        assert_eq!(creator("rdvz-4242-va"), None);
        assert_eq!(creator("rdvn-x-0a"), None);
        assert_eq!(creator("other"), None);
    }

    #[test]
    fn interface_names_fit_the_kernel_limit_and_differ() {
        let (a, b) = veth_names(4_194_304, 9_999);
        assert!(a.len() <= 15 && b.len() <= 15, "{a} {b}");
        assert_ne!(a, b);
        assert_ne!(veth_names(12, 3).0, veth_names(1, 23).0);
    }
}
