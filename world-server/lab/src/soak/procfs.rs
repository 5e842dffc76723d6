//! What the soak reads about the run's processes from `/proc` and about its shared memory
//! from `/dev/shm`: resident memory, open files, the server's children, and bytes held.

use std::path::Path;

/// Resident memory of `pid` in bytes (`VmRSS` of `/proc/PID/status`); `None` once it is gone.
pub fn rss_bytes(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Open files of `pid` (entries of `/proc/PID/fd`); `None` once it is gone.
pub fn open_files(pid: u32) -> Option<u64> {
    Some(std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64)
}

/// A child of the server, by what its command line says it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Child {
    /// A robot's agent (`--id K` on its command line).
    Agent { pid: u32, robot: u32 },
    /// The recorder (`--out FILE`).
    Recorder { pid: u32 },
}

/// The recorder's pid among `children`, if it runs.
pub fn recorder_pid(children: &[Child]) -> Option<u32> {
    children.iter().find_map(|c| match *c {
        Child::Recorder { pid } => Some(pid),
        Child::Agent { .. } => None,
    })
}

/// The children of `parent` that belong to run `run` (`--run RUN` on their command line).
pub fn run_children(parent: u32, run: &str) -> Vec<Child> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut out: Vec<Child> = entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| parent_of(pid) == Some(parent))
        .filter_map(|pid| classify(pid, &cmdline(pid)?, run))
        .collect();
    out.sort_by_key(|c| match *c {
        Child::Agent { robot, .. } => (0, robot),
        Child::Recorder { pid } => (1, pid),
    });
    out
}

/// Processes whose command line names run `run` (`--run RUN`), whoever their parent: after
/// the run none may be left.
pub fn processes_of_run(run: &str) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| cmdline(pid).is_some_and(|a| names_run(&a, run)))
        .collect()
}

fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The name in parentheses may hold spaces: the fields follow the last ')'.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

fn cmdline(pid: u32) -> Option<Vec<String>> {
    let raw = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    Some(
        raw.split(|b| *b == 0)
            .filter(|a| !a.is_empty())
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect(),
    )
}

fn value_of<'a>(args: &'a [String], flag: &str) -> Option<&'a str> {
    let at = args.iter().position(|a| a == flag)?;
    args.get(at + 1).map(String::as_str)
}

fn names_run(args: &[String], run: &str) -> bool {
    value_of(args, "--run") == Some(run)
}

fn classify(pid: u32, args: &[String], run: &str) -> Option<Child> {
    if !names_run(args, run) {
        return None;
    }
    if let Some(robot) = value_of(args, "--id").and_then(|v| v.parse().ok()) {
        return Some(Child::Agent { pid, robot });
    }
    value_of(args, "--out").map(|_| Child::Recorder { pid })
}

/// Bytes of memory the run's shared-memory objects hold: the `/dev/shm` files that start
/// with `prefix` and everything under `root` (the run's iceoryx2 root), counted in allocated
/// blocks (what they cost in memory, not their nominal size), with the number of files.
pub fn shm_usage(prefix: &str, root: &Path) -> (u64, u64) {
    use std::os::unix::fs::MetadataExt as _;
    let mut usage = (0, 0);
    let mut add = |m: &std::fs::Metadata| {
        usage.0 += m.blocks() * 512;
        usage.1 += 1;
    };
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let ours = e
                .file_name()
                .to_str()
                .is_some_and(|f| f.starts_with(prefix));
            if let (true, Ok(m)) = (ours, e.metadata()) {
                add(&m);
            }
        }
    }
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            match e.metadata() {
                Ok(m) if m.is_dir() => stack.push(e.path()),
                Ok(m) => add(&m),
                Err(_) => {}
            }
        }
    }
    usage
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_memory_and_open_files_and_a_parent() {
        let me = std::process::id();
        assert!(rss_bytes(me).unwrap() > 0);
        assert!(open_files(me).unwrap() >= 3);
        assert_eq!(
            parent_of(me),
            Some(std::os::unix::process::parent_id()),
            "the field after the name"
        );
        assert_eq!(rss_bytes(u32::MAX), None);
    }

    #[test]
    fn agents_and_the_recorder_are_told_apart_by_their_flags() {
        let args = |s: &str| s.split(' ').map(String::from).collect::<Vec<_>>();
        assert_eq!(
            classify(
                7,
                &args("robot-agent --run r-1 --id 3 --join-timeout 2"),
                "r-1"
            ),
            Some(Child::Agent { pid: 7, robot: 3 })
        );
        assert_eq!(
            classify(8, &args("recorder --run r-1 --out x.mcap"), "r-1"),
            Some(Child::Recorder { pid: 8 })
        );
        assert_eq!(
            classify(9, &args("robot-agent --run r-2 --id 3"), "r-1"),
            None
        );
    }

    #[test]
    fn shared_memory_is_counted_by_prefix_and_under_the_root() {
        let root = std::env::temp_dir().join(format!("soak-procfs-{}", std::process::id()));
        std::fs::create_dir_all(root.join("sub")).unwrap();
        std::fs::write(root.join("sub/a"), vec![1u8; 10_000]).unwrap();
        let (bytes, files) = shm_usage("no-such-prefix-of-any-object-", &root);
        std::fs::remove_dir_all(&root).unwrap();
        assert_eq!(files, 1);
        assert!(bytes >= 10_000, "{bytes}");
    }
}
