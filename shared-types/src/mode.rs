/// The behaviour a controller used for one tick. Reported with every command so the world
/// can count ticks per mode without looking inside the agent.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    /// Nothing within `d`: pure go-to-goal (modified NSB mode 1).
    #[default]
    GoToGoal = 0,
    /// An obstacle within `d` outside follow-wall: obstacle avoidance on top.
    AvoidObstacle = 1,
    /// A robot within `d`, no obstacle (modified NSB mode 4).
    AvoidRobot = 2,
    /// An obstacle and a robot within `d`, outside follow-wall.
    AvoidObstacleRobot = 3,
    /// Following an obstacle boundary, no robot within `d` (modified NSB mode 2).
    FollowWall = 4,
    /// Following an obstacle boundary with a robot within `d` (modified NSB mode 3).
    FollowWallAvoidRobot = 5,
    /// No valid command reached the world this tick; the robot held still.
    Missed = 6,
    /// The barrier certificate's QP had no solution (or the solver failed): the agent
    /// commanded zero velocity (`cbf`, and the safety filter of `robust-nsb`).
    BarrierStop = 7,
}

impl Mode {
    pub const ALL: [Mode; 8] = [
        Mode::GoToGoal,
        Mode::AvoidObstacle,
        Mode::AvoidRobot,
        Mode::AvoidObstacleRobot,
        Mode::FollowWall,
        Mode::FollowWallAvoidRobot,
        Mode::Missed,
        Mode::BarrierStop,
    ];

    /// The stable name used in summaries, recordings and tables.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::GoToGoal => "go-to-goal",
            Mode::AvoidObstacle => "avoid-obstacle",
            Mode::AvoidRobot => "avoid-robot",
            Mode::AvoidObstacleRobot => "avoid-obstacle-robot",
            Mode::FollowWall => "follow-wall",
            Mode::FollowWallAvoidRobot => "follow-wall-avoid-robot",
            Mode::Missed => "missed",
            Mode::BarrierStop => "barrier-stop",
        }
    }

    /// Decodes a mode sent over the wire; unknown values are `None` (the command is refused).
    pub const fn from_u32(v: u32) -> Option<Mode> {
        if (v as usize) < Self::ALL.len() {
            Some(Self::ALL[v as usize])
        } else {
            None
        }
    }

    pub fn is_follow_wall(self) -> bool {
        matches!(self, Mode::FollowWall | Mode::FollowWallAvoidRobot)
    }
}

/// Ticks spent in each mode, indexed by `Mode as usize`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ModeCounts(pub [u64; Mode::ALL.len()]);

impl ModeCounts {
    pub fn add(&mut self, mode: Mode) {
        self.0[mode as usize] += 1;
    }

    pub fn get(&self, mode: Mode) -> u64 {
        self.0[mode as usize]
    }

    /// `(name, ticks)` for every mode, in a stable order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, u64)> + '_ {
        Mode::ALL.iter().map(|m| (m.name(), self.0[*m as usize]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_values_round_trip() {
        for m in Mode::ALL {
            assert_eq!(Mode::from_u32(m as u32), Some(m));
        }
        assert_eq!(Mode::from_u32(Mode::ALL.len() as u32), None);
    }

    #[test]
    fn names_are_unique() {
        let mut names: Vec<_> = Mode::ALL.iter().map(|m| m.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), Mode::ALL.len());
    }
}
