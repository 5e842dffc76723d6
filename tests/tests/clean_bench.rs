//! `world-server clean` also removes what a killed `bench` leaves: its bare floor's shared
//! memory (`rdvfl-<pid>-<k>` roots, `rdvfl_<pid>_<k>_*` objects) and the network namespaces
//! of its veth row (`rdvn-<pid>-...`), each only when the process that made it is gone.

use rendezvous_tests::{Scratch, bin};
use std::path::Path;
use std::process::Command;

/// The pid of a process that has exited (pids are not reused this soon).
fn dead_pid() -> u32 {
    let mut c = Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    pid
}

fn clean(dir: &Scratch) -> String {
    let o = Command::new(bin("world-server"))
        .arg("clean")
        .env(shared_types::services::RUNS_DIR_ENV, dir.path("runs"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// One test: two `clean`s running at once would take each other's leftovers.
#[test]
fn clean_removes_what_a_dead_bench_left_and_keeps_what_live_ones_hold() {
    let dir = Scratch::new("clean-bench");
    let (dead, live) = (dead_pid(), std::process::id());
    let (stale_ns, live_ns) = (format!("rdvn-{dead}-0a"), format!("rdvn-{live}-99a"));
    for ns in [&stale_ns, &live_ns] {
        let o = Command::new("ip")
            .args(["netns", "add", ns])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "this test needs `ip netns` as root: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }

    let shm = Path::new("/dev/shm");
    let stale_root = shm.join(format!("rdvfl-{dead:x}-0"));
    let stale_obj = shm.join(format!("rdvfl_{dead:x}_0_iox2_test"));
    let live_root = shm.join(format!("rdvfl-{live:x}-77"));
    std::fs::create_dir_all(stale_root.join("nodes")).unwrap();
    std::fs::write(&stale_obj, b"x").unwrap();
    std::fs::create_dir_all(&live_root).unwrap();

    let out = clean(&dir);
    let (live_kept, listed) = (live_root.exists(), namespaces());
    let _ = std::fs::remove_dir_all(&live_root);
    let _ = Command::new("ip").args(["netns", "del", &live_ns]).output();
    let _ = Command::new("ip")
        .args(["netns", "del", &stale_ns])
        .output();

    assert!(!stale_root.exists() && !stale_obj.exists(), "{out}");
    assert!(live_kept, "a live bench's floor is left alone: {out}");
    assert!(
        out.contains(&format!("{dead:x}-0")),
        "the floor is named: {out}"
    );
    assert!(!listed.contains(&stale_ns), "{out}\n{listed}");
    assert!(
        listed.contains(&live_ns),
        "a live creator's namespace stays: {listed}"
    );
    assert!(out.contains(&stale_ns), "{out}");
}

fn namespaces() -> String {
    let o = Command::new("ip").args(["netns", "list"]).output().unwrap();
    String::from_utf8_lossy(&o.stdout).into_owned()
}
