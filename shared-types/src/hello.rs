//! What moved the robots, as the agents said it: each agent's [`AgentHello`] kept as a file
//! in its run's directory, `<run dir>/agents/<robot>.hello` (the wire form of `wire.rs`),
//! so the summary and the recorder read the same thing whatever the transport.
//!
//! An iceoryx2 agent (Rust or Python) writes its own file before it says it joined; over
//! Zenoh the server writes the file of every hello it receives (the agent may be on another
//! host). A restarted agent's file replaces the one before: the last agent of a robot counts.

use crate::services::{RunId, run_dir};
use crate::wire::{AgentHello, decode_hello, encode_hello};
use std::path::{Path, PathBuf};

/// `<run dir>/agents/<robot>.hello`.
pub fn hello_file(run: &RunId, robot: u32) -> PathBuf {
    file_in(&run_dir(run), robot)
}

fn file_in(run_dir: &Path, robot: u32) -> PathBuf {
    run_dir.join("agents").join(format!("{robot}.hello"))
}

/// Writes robot `robot`'s hello (into a temporary file renamed into place, so a reader never
/// sees half of one).
pub fn write(run: &RunId, robot: u32, hello: &AgentHello) -> std::io::Result<()> {
    write_in(&run_dir(run), robot, hello)
}

fn write_in(run_dir: &Path, robot: u32, hello: &AgentHello) -> std::io::Result<()> {
    let file = file_in(run_dir, robot);
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = file.with_extension(format!("hello.{}", std::process::id()));
    std::fs::write(&tmp, encode_hello(hello))?;
    std::fs::rename(&tmp, &file)
}

/// Every robot's hello, `None` where no agent said one (or its file is unreadable).
pub fn read_all(run: &RunId, robots: usize) -> Vec<Option<AgentHello>> {
    read_all_in(&run_dir(run), robots)
}

fn read_all_in(run_dir: &Path, robots: usize) -> Vec<Option<AgentHello>> {
    (0..robots as u32)
        .map(|i| {
            let bytes = std::fs::read(file_in(run_dir, i)).ok()?;
            decode_hello(&bytes).ok()
        })
        .collect()
}

/// Robots that ran one controller, as the summary and the recording's metadata list them.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ControllerGroup {
    pub controller: String,
    pub version: String,
    pub robots: Vec<u32>,
}

/// The robots of each distinct hello, in order of each group's first robot.
pub fn group(hellos: &[Option<AgentHello>]) -> Vec<ControllerGroup> {
    let mut groups: Vec<ControllerGroup> = Vec::new();
    for (i, h) in hellos.iter().enumerate() {
        let Some(h) = h else { continue };
        match groups
            .iter_mut()
            .find(|g| g.controller == h.controller && g.version == h.version)
        {
            Some(g) => g.robots.push(i as u32),
            None => groups.push(ControllerGroup {
                controller: h.controller.clone(),
                version: h.version.clone(),
                robots: vec![i as u32],
            }),
        }
    }
    groups
}

/// Robots whose agent said nothing.
pub fn unreported(hellos: &[Option<AgentHello>]) -> Vec<u32> {
    (0..hellos.len() as u32)
        .filter(|&i| hellos[i as usize].is_none())
        .collect()
}

/// `0-3, 5, 7-9`: robot ids as ranges, for tables.
pub fn ranges(ids: &[u32]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut k = 0;
    while k < ids.len() {
        let start = ids[k];
        while k + 1 < ids.len() && ids[k + 1] == ids[k] + 1 {
            k += 1;
        }
        out.push(if ids[k] == start {
            start.to_string()
        } else {
            format!("{start}-{}", ids[k])
        });
        k += 1;
    }
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_are_grouped_by_what_they_said_and_the_silent_ones_named() {
        let rust = AgentHello::new("modified-nsb", "robot-agent 0.1.0");
        let py = AgentHello::new("nsb.py:controller", "rendezvous_agent 0.1.0 (Python 3.11)");
        let hellos = vec![
            Some(py.clone()),
            Some(rust.clone()),
            Some(rust.clone()),
            None,
            Some(rust.clone()),
        ];
        let g = group(&hellos);
        assert_eq!(g.len(), 2);
        assert_eq!(
            (g[0].controller.as_str(), g[0].robots.clone()),
            ("nsb.py:controller", vec![0])
        );
        assert_eq!(g[1].robots, vec![1, 2, 4]);
        assert_eq!(unreported(&hellos), vec![3]);
        assert_eq!(ranges(&[0, 1, 2, 3, 5, 7, 8, 9]), "0-3, 5, 7-9");
        assert_eq!(ranges(&[]), "");
    }

    #[test]
    fn a_hello_file_is_read_back_and_a_missing_one_is_none() {
        let dir = std::env::temp_dir().join(format!("rdv-hello-test-{}", std::process::id()));
        let h = AgentHello::new("orca", "robot-agent 0.1.0");
        write_in(&dir, 1, &h).unwrap();
        assert_eq!(read_all_in(&dir, 3), vec![None, Some(h), None]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
