//! A run whose agents failed measured nothing: every agent down at the end, or an agent that
//! died before its robot had one valid command (a broken agent program: ten Python agents
//! once died at their first tick and the run still exited 0 with 53,251 missed commands).
//! Such a run still ends normally (summary, table, recording) but exits
//! [`AGENTS_FAILED_EXIT`]; a run that loses some agents mid-run goes on and exits as before.

use super::RunError;
use super::observe::{Observer, WallClock};
use super::summary::RunSummary;
use crate::sim::TickView;
use crate::sim::world::Applied;
use crate::transport::{LinkEvent, LinkEventKind};

/// The exit code of a finished run whose agents failed (docs/run-contract.md).
pub const AGENTS_FAILED_EXIT: u8 = 3;

/// The summary's `agents_failed`: why the run measured nothing.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AgentsFailed {
    /// Every robot's agent was down at the end of the run.
    pub all_down: bool,
    /// Robots whose agent died before the robot had one valid command.
    pub died_before_first_command: Vec<u32>,
}

impl AgentsFailed {
    /// The end table's line.
    pub fn table_line(&self, robots: usize) -> String {
        let mut parts = Vec::new();
        if self.all_down {
            parts.push(format!("all {robots} agents were down at the end"));
        }
        let early = &self.died_before_first_command;
        if !early.is_empty() {
            let shown: Vec<String> = early.iter().take(10).map(u32::to_string).collect();
            let more = early.len().saturating_sub(shown.len());
            parts.push(format!(
                "{} died before their first valid command (robot {}{})",
                early.len(),
                shown.join(", "),
                if more > 0 {
                    format!(", and {more} more")
                } else {
                    String::new()
                }
            ));
        }
        format!(
            "{}: the run measured nothing (exit {AGENTS_FAILED_EXIT})",
            parts.join("; ")
        )
    }
}

/// Watches each robot's agent: whether it answered validly yet, whether it is up.
pub struct AgentFailures {
    answered: Vec<bool>,
    up: Vec<bool>,
    died_unanswered: Vec<bool>,
    /// A link with agent processes reported any event (in-process agents cannot die).
    any_event: bool,
}

impl AgentFailures {
    pub fn new(n: usize) -> Self {
        Self {
            answered: vec![false; n],
            up: vec![true; n],
            died_unanswered: vec![false; n],
            any_event: false,
        }
    }

    /// `None` unless the agents failed.
    pub fn verdict(&self) -> Option<AgentsFailed> {
        let all_down = self.any_event && !self.up.is_empty() && self.up.iter().all(|u| !u);
        let early: Vec<u32> = (0..self.died_unanswered.len())
            .filter(|&i| self.died_unanswered[i])
            .map(|i| i as u32)
            .collect();
        (all_down || !early.is_empty()).then_some(AgentsFailed {
            all_down,
            died_before_first_command: early,
        })
    }
}

impl AgentFailures {
    fn event(&mut self, e: &LinkEvent) {
        let i = e.robot as usize;
        self.any_event = true;
        match e.kind {
            LinkEventKind::Down => {
                self.up[i] = false;
                if !self.answered[i] {
                    self.died_unanswered[i] = true;
                }
            }
            LinkEventKind::Up => self.up[i] = true,
        }
    }
}

impl Observer for AgentFailures {
    fn observe(&mut self, view: &TickView<'_>, _: &WallClock) -> Result<(), RunError> {
        // This tick's commands first: one that arrived valid was sent before any death.
        for (i, step) in view.robots.iter().enumerate() {
            if matches!(step.applied, Applied::Ok(_)) {
                self.answered[i] = true;
            }
        }
        view.events.iter().for_each(|e| self.event(e));
        Ok(())
    }

    fn summarise(&self, s: &mut RunSummary) {
        s.agents_failed = self.verdict();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(f: &mut AgentFailures, robot: u32, kind: LinkEventKind) {
        f.event(&LinkEvent { robot, kind });
    }

    fn down(f: &mut AgentFailures, robot: u32) {
        event(f, robot, LinkEventKind::Down);
    }

    #[test]
    fn some_agents_lost_after_answering_is_no_failure() {
        let mut f = AgentFailures::new(3);
        f.answered = vec![true; 3];
        down(&mut f, 1);
        assert_eq!(f.verdict(), None);
        // Every agent down, then one restarted: not all down at the end.
        down(&mut f, 0);
        down(&mut f, 2);
        event(&mut f, 2, LinkEventKind::Up);
        assert_eq!(f.verdict(), None);
    }

    #[test]
    fn all_down_or_one_dead_before_answering_is() {
        let mut f = AgentFailures::new(2);
        f.answered = vec![true, true];
        down(&mut f, 0);
        down(&mut f, 1);
        assert!(f.verdict().unwrap().all_down);
        let mut f = AgentFailures::new(2);
        f.answered = vec![true, false];
        down(&mut f, 1);
        let v = f.verdict().unwrap();
        assert_eq!(
            (v.all_down, &v.died_before_first_command[..]),
            (false, &[1][..])
        );
        assert!(v.table_line(2).contains("exit 3"));
    }
}
