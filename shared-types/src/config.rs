use crate::Point2;
#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

/// Which control law an agent runs.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("rendezvous::ControllerKind")
)]
pub enum ControllerKind {
    GoToGoal = 0,
    /// Antonelli's hierarchical null-space-based control.
    Nsb = 1,
    /// The paper's modified NSB with follow-wall (Section 5).
    #[default]
    ModifiedNsb = 2,
    /// This project's variant of modified NSB that survives the paper rule's failure modes.
    RobustNsb = 3,
    /// ORCA (van den Berg et al. 2011), the field's decentralised baseline.
    Orca = 4,
    /// Safety barrier certificates (Wang, Ames & Egerstedt 2017) around go-to-goal.
    Cbf = 5,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 6] = [
        ControllerKind::GoToGoal,
        ControllerKind::Nsb,
        ControllerKind::ModifiedNsb,
        ControllerKind::RobustNsb,
        ControllerKind::Orca,
        ControllerKind::Cbf,
    ];

    pub const fn name(self) -> &'static str {
        match self {
            ControllerKind::GoToGoal => "go-to-goal",
            ControllerKind::Nsb => "nsb",
            ControllerKind::ModifiedNsb => "modified-nsb",
            ControllerKind::RobustNsb => "robust-nsb",
            ControllerKind::Orca => "orca",
            ControllerKind::Cbf => "cbf",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The follow-wall direction rule of `modified-nsb`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("rendezvous::Circulation")
)]
pub enum Circulation {
    /// The paper's inner-product test (Eq. 38), chosen per robot on entering follow-wall.
    #[default]
    Paper = 0,
    Clockwise = 1,
    CounterClockwise = 2,
}

impl Circulation {
    pub const ALL: [Circulation; 3] = [
        Circulation::Paper,
        Circulation::Clockwise,
        Circulation::CounterClockwise,
    ];

    pub const fn name(self) -> &'static str {
        match self {
            Circulation::Paper => "paper",
            Circulation::Clockwise => "clockwise",
            Circulation::CounterClockwise => "counter-clockwise",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// Gains and limits of the control law, as in the scenario's `[controller]` and `[robots]`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("rendezvous::ControllerParams")
)]
pub struct ControllerParams {
    pub kind: ControllerKind,
    pub circulation: Circulation,
    /// Lambda_GTG (Eq. 19).
    pub k_gtg: f64,
    /// Lambda_ob (Eq. 15), used for obstacles and robots alike.
    pub lambda_ob: f64,
    /// k_a (Eq. 37): follow-wall tangential speed.
    pub k_fw: f64,
    /// d, the safe distance.
    pub safe_distance: f64,
    pub max_speed: f64,
    /// gamma (1/s), the barrier certificate's class-K gain: `h` may shrink at most at rate
    /// `gamma h` (`cbf`, and the safety filter at the end of `robust-nsb`). Added after the
    /// first layout, at the end, so every earlier field keeps its offset.
    pub gamma: f64,
    /// D, the distance the barrier keeps between robot centres and from the sensed obstacle
    /// point (`h = |x - x_j|^2 - D^2`); the scenario's default is `d`.
    pub barrier_distance: f64,
}

/// The default barrier gain gamma (1/s): a robot closing on another at the sensing range (4)
/// with `D = d = 2` is not slowed yet, and the discrete-time guarantee (`gamma dt <= 1`)
/// holds down to `dt = 0.2 s`.
pub const DEFAULT_GAMMA: f64 = 5.0;

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            kind: ControllerKind::ModifiedNsb,
            circulation: Circulation::Paper,
            k_gtg: 1.0,
            lambda_ob: 5.0,
            k_fw: 2.0,
            safe_distance: 2.0,
            max_speed: 3.0,
            gamma: DEFAULT_GAMMA,
            barrier_distance: 2.0,
        }
    }
}

/// What an agent is told once, at start: who it is, where to go and how to steer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("rendezvous::AgentConfig")
)]
pub struct AgentConfig {
    pub robot_id: u32,
    pub _reserved: u32,
    /// The rendezvous point `c`.
    pub goal: Point2,
    pub params: ControllerParams,
}
