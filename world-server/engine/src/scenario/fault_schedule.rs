//! Faults that change during a run: `[[faults.schedule]]` windows of extra command drop, in
//! ticks, so the fault stage applies them by tick number (never by the wall clock) and a
//! lockstep run with a schedule is as reproducible as one without.

use serde::Serialize;

/// One `[[faults.schedule]]` entry, in ticks: every robot's commands are dropped with
/// probability `drop` on the ticks of each window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScheduledDrop {
    /// The first tick of the first window.
    pub from_tick: u64,
    /// Ticks per window (at least 1).
    pub for_ticks: u64,
    /// Ticks from the start of one window to the next (at least `for_ticks`); `None`: once.
    pub every_ticks: Option<u64>,
    /// Probability that a command is dropped inside the window, 0 to 1.
    pub drop: f64,
}

impl ScheduledDrop {
    /// Whether `tick` lies inside one of this entry's windows.
    pub fn covers(&self, tick: u64) -> bool {
        let Some(since) = tick.checked_sub(self.from_tick) else {
            return false;
        };
        let into = match self.every_ticks {
            Some(every) => since % every,
            None => since,
        };
        into < self.for_ticks
    }
}

/// Every `[[faults.schedule]]` entry of a scenario (empty: nothing changes during the run).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(transparent)]
pub struct FaultSchedule(pub Vec<ScheduledDrop>);

impl FaultSchedule {
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The probability that a command of `tick` is dropped by the schedule: windows that
    /// overlap drop independently, `1 - prod(1 - drop)`; 0 outside every window.
    pub fn drop_at(&self, tick: u64) -> f64 {
        let kept: f64 = self
            .0
            .iter()
            .filter(|w| w.covers(tick))
            .map(|w| 1.0 - w.drop)
            .product();
        1.0 - kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::FaultSpec;

    fn window(from_tick: u64, for_ticks: u64, every_ticks: Option<u64>) -> ScheduledDrop {
        ScheduledDrop {
            from_tick,
            for_ticks,
            every_ticks,
            drop: 0.5,
        }
    }

    #[test]
    fn a_repeating_window_covers_its_ticks_and_no_others() {
        let w = window(10, 3, Some(20));
        let covered: Vec<u64> = (0..60).filter(|&t| w.covers(t)).collect();
        assert_eq!(covered, [10, 11, 12, 30, 31, 32, 50, 51, 52]);
        let once = window(10, 3, None);
        let covered: Vec<u64> = (0..60).filter(|&t| once.covers(t)).collect();
        assert_eq!(covered, [10, 11, 12]);
    }

    fn parse(schedule: &str) -> Result<crate::scenario::Scenario, String> {
        let text = format!(
            "name = \"s\"\n[world]\nbounds = [[0.0, 0.0], [10.0, 10.0]]\nduration = 5.0\n\
             [robots]\nradius = 0.5\nsafe_distance = 2.0\nsensing_range = 4.0\nmax_speed = 1.0\n\
             positions = [[1.0, 1.0]]\n[rendezvous]\npoint = [5.0, 5.0]\n\
             [controller]\nkind = \"nsb\"\n{schedule}"
        );
        crate::scenario::Scenario::parse(&text, std::path::Path::new("s.toml"), &Default::default())
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_file_gives_windows_in_ticks_and_bad_ones_are_refused_by_field() {
        let s =
            parse("[[faults.schedule]]\nfrom_s = 0.5\nfor_s = 0.1\nevery_s = 1.0\ndrop = 0.5\n")
                .unwrap();
        assert_eq!(s.fault_schedule.0, [window(50, 10, Some(100))]);
        assert!(
            s.faults.iter().all(FaultSpec::is_none),
            "no per-robot fault"
        );
        assert!(parse("").unwrap().fault_schedule.is_empty());
        for (entry, field) in [
            ("for_s = 0.1\ndrop = 1.5", "faults.schedule[0].drop"),
            ("for_s = 0.001\ndrop = 0.5", "faults.schedule[0].for_s"),
            (
                "for_s = 1.0\nevery_s = 0.5\ndrop = 0.5",
                "faults.schedule[0].every_s",
            ),
            (
                "from_s = -1.0\nfor_s = 1.0\ndrop = 0.5",
                "faults.schedule[0].from_s",
            ),
            ("for_s = 1.0\ndrop = 0.5\nsensing_loss = 0.1", "schedule"),
        ] {
            let e = parse(&format!("[[faults.schedule]]\n{entry}\n")).unwrap_err();
            assert!(e.contains(field), "{entry}: {e}");
        }
    }

    #[test]
    fn overlapping_windows_drop_independently() {
        let s = FaultSchedule(vec![window(0, 10, None), window(5, 10, None)]);
        assert_eq!(s.drop_at(2), 0.5);
        assert_eq!(s.drop_at(7), 0.75);
        assert_eq!(s.drop_at(20), 0.0);
        assert_eq!(FaultSchedule::default().drop_at(3), 0.0);
    }
}
