//! What the soak does to the run: an agent chosen from a seeded stream killed (SIGKILL)
//! every `kill_every` seconds, for the server to notice and restart, and the recorder killed
//! once.

use super::SoakSpec;
use super::procfs::Child;
use rendezvous_engine::rng::SplitMix64;
use serde::Serialize;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// The stream of the soak's choices (which agent dies), apart from every stream of the run.
const KILL_STREAM: u64 = 0x736f_616b_0000_0000;

/// An agent the soak killed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Kill {
    /// Seconds after the run's first tick.
    pub t: f64,
    pub robot: u32,
    pub pid: u32,
}

/// The agent kills: when the next is due and which agent it takes.
pub struct Chaos {
    pub kills: Vec<Kill>,
    every: f64,
    next: f64,
    /// No kill after this: the last one must have time to be noticed and restarted.
    last: f64,
    rng: SplitMix64,
    /// Agent processes by pid, with when the soak first saw each.
    seen: HashMap<u32, Instant>,
}

/// How long an agent must have been running before it may be killed: a restarted one gets
/// time to join again first, so every kill is of a live agent.
const SETTLED: Duration = Duration::from_secs(2);

impl Chaos {
    pub fn new(spec: &SoakSpec) -> Self {
        Self {
            kills: Vec::new(),
            every: spec.kill_every_s,
            next: spec.kill_every_s,
            last: spec.duration_s - spec.kill_every_s.max(5.0),
            rng: SplitMix64::stream(spec.seed, KILL_STREAM),
            seen: HashMap::new(),
        }
    }

    /// At `t` seconds into the run, with the run's `children` now: the agent to kill when a
    /// kill is due (noted as killed; [`kill`] does it). A due kill with no agent old enough
    /// waits for the next look.
    pub fn due(&mut self, t: f64, now: Instant, children: &[Child]) -> Option<Kill> {
        let agents: Vec<(u32, u32)> = children
            .iter()
            .filter_map(|c| match *c {
                Child::Agent { pid, robot } => Some((pid, robot)),
                Child::Recorder { .. } => None,
            })
            .collect();
        self.seen
            .retain(|pid, _| agents.iter().any(|a| a.0 == *pid));
        for &(pid, _) in &agents {
            self.seen.entry(pid).or_insert(now);
        }
        if t < self.next || self.next > self.last {
            return None;
        }
        let ready: Vec<(u32, u32)> = agents
            .into_iter()
            .filter(|(pid, _)| now.duration_since(self.seen[pid]) >= SETTLED)
            .collect();
        if ready.is_empty() {
            return None;
        }
        let (pid, robot) = ready[(self.rng.next_u64() % ready.len() as u64) as usize];
        self.seen.remove(&pid);
        let k = Kill { t, robot, pid };
        self.kills.push(k);
        self.next += self.every;
        Some(k)
    }

    /// Kills per robot, for the check against the summary's `per_robot`.
    pub fn per_robot(&self, robots: usize) -> Vec<u64> {
        let mut n = vec![0; robots];
        for k in &self.kills {
            if let Some(c) = n.get_mut(k.robot as usize) {
                *c += 1;
            }
        }
        n
    }
}

/// SIGKILL to `pid`, a child of the run's server (never a group: a pid that is not a
/// single process's is refused).
pub fn kill(pid: u32) {
    if pid > 1 && pid <= i32::MAX as u32 {
        shared_types::children::signal(pid, libc::SIGKILL);
    }
}

/// Kills the recorder among `children`; `false` when there is none to kill.
pub fn kill_recorder(children: &[Child]) -> bool {
    let Some(pid) = super::procfs::recorder_pid(children) else {
        return false;
    };
    kill(pid);
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// Kills fall every `kill_every` from the first, none in the last stretch, each on an
    /// agent seen for long enough; the choice follows the seed (nothing is signalled here).
    #[test]
    fn kills_are_due_every_period_and_the_choice_follows_the_seed() {
        let spec = SoakSpec {
            duration_s: 30.0,
            ..SoakSpec::full(PathBuf::new(), PathBuf::new(), PathBuf::new())
        };
        let agents: Vec<Child> = (0..8)
            .map(|r| Child::Agent {
                pid: 4_000_000_000 + r,
                robot: r,
            })
            .collect();
        let choose = |seed| {
            let mut c = Chaos::new(&SoakSpec {
                seed,
                ..spec.clone()
            });
            let t0 = Instant::now();
            c.due(0.0, t0, &agents);
            for step in 1..=300 {
                let t = step as f64 * 0.1;
                // Every killed agent is back at once, under a new pid.
                let now: Vec<Child> = agents
                    .iter()
                    .map(|a| match *a {
                        Child::Agent { pid, robot } => Child::Agent {
                            pid: pid
                                + 100 * c.kills.iter().filter(|k| k.robot == robot).count() as u32,
                            robot,
                        },
                        other => other,
                    })
                    .collect();
                c.due(t, t0 + Duration::from_secs_f64(t), &now);
            }
            c
        };
        let a = choose(1);
        let times: Vec<f64> = a
            .kills
            .iter()
            .map(|k| (k.t * 10.0).round() / 10.0)
            .collect();
        assert_eq!(times, [5.0, 10.0, 15.0, 20.0, 25.0], "none after 30 - 5 s");
        assert_eq!(a.per_robot(8).iter().sum::<u64>(), 5);
        let robots = |c: &Chaos| c.kills.iter().map(|k| k.robot).collect::<Vec<_>>();
        assert_eq!(
            robots(&a),
            robots(&choose(1)),
            "the same seed, the same agents"
        );
        assert_ne!(robots(&a), robots(&choose(2)), "another seed, other agents");
    }
}
