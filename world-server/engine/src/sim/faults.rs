//! Fault injection for decentralisation and latency experiments: sensing and command delays
//! in ticks, extra wall-clock delay in realtime runs, dropped commands, Gaussian noise on
//! sensed positions and per-robot sensing ranges. Noise and drops are drawn in the world
//! server from per-robot streams of the scenario seed, so lockstep runs stay reproducible.

use crate::rng::SplitMix64;
use shared_types::{MAX_NEIGHBOURS, Point2, Sensing};

pub use crate::scenario::FaultSpec;

const NOISE_STREAM: u64 = 0x6e6f_6973_6500_0000;
const DROP_STREAM: u64 = 0x6472_6f70_0000_0000;

/// Applies the faults of every robot, tick by tick. Without faults it is a no-op.
pub struct Injector {
    specs: Vec<FaultSpec>,
    noise: Vec<SplitMix64>,
    drops: Vec<SplitMix64>,
    /// Past sensings, `history[k % depth][robot]`.
    history: Vec<Vec<Sensing>>,
    /// Past velocities, `pending[k % depth][robot]`.
    pending: Vec<Vec<Option<Point2>>>,
    pub dropped: Vec<u64>,
    active: bool,
}

impl Injector {
    pub fn new(specs: Vec<FaultSpec>, seed: u64) -> Self {
        let n = specs.len();
        let active = specs.iter().any(|s| !s.is_none());
        // Ring depths: one slot more than the longest delay.
        let depth = |delay: fn(&FaultSpec) -> u32| {
            specs.iter().map(|s| delay(s) as usize).max().unwrap_or(0) + 1
        };
        let sdepth = depth(|s| s.sensing_delay_ticks);
        let cdepth = depth(|s| s.command_delay_ticks);
        Self {
            noise: (0..n as u64)
                .map(|i| SplitMix64::stream(seed, NOISE_STREAM ^ i))
                .collect(),
            drops: (0..n as u64)
                .map(|i| SplitMix64::stream(seed, DROP_STREAM ^ i))
                .collect(),
            history: if active {
                vec![vec![Sensing::default(); n]; sdepth]
            } else {
                Vec::new()
            },
            pending: if active {
                vec![vec![None; n]; cdepth]
            } else {
                Vec::new()
            },
            dropped: vec![0; n],
            specs,
            active,
        }
    }

    pub fn active(&self) -> bool {
        self.active
    }

    pub fn spec(&self, i: usize) -> &FaultSpec {
        &self.specs[i]
    }

    /// Turns the true sensing of `tick` into what each robot receives: range-limited, noisy
    /// and delayed. The delivered message carries the current tick, so the agent cannot tell.
    pub fn sensing(&mut self, tick: u64, truth: &[Sensing], out: &mut [Sensing]) {
        if !self.active {
            out.copy_from_slice(truth);
            return;
        }
        let depth = self.history.len() as u64;
        let slot = (tick % depth) as usize;
        for (i, s) in truth.iter().enumerate() {
            let spec = self.specs[i];
            let mut s = *s;
            if let Some(r) = spec.sensing_range {
                limit_range(&mut s, r);
            }
            if spec.noise > 0.0 {
                perturb(&mut s, spec.noise, &mut self.noise[i]);
            }
            self.history[slot][i] = s;
        }
        for (i, o) in out.iter_mut().enumerate() {
            let delay = (self.specs[i].sensing_delay_ticks as u64).min(tick);
            let mut s = self.history[((tick - delay) % depth) as usize][i];
            s.tick = truth[i].tick;
            s.sim_time = truth[i].sim_time;
            *o = s;
        }
    }

    /// The velocity robot `i` moves with at `tick`, given what its command says now: drops
    /// it with the robot's drop probability and delays it by its command delay. `None`: the
    /// robot holds still this tick.
    pub fn command(&mut self, i: usize, tick: u64, v: Option<Point2>) -> Option<Point2> {
        if !self.active {
            return v;
        }
        let spec = self.specs[i];
        // One draw per tick whatever happens, so streams stay aligned across variants.
        let draw = self.drops[i].next_f64();
        let v = match v {
            Some(_) if draw < spec.drop => {
                self.dropped[i] += 1;
                None
            }
            v => v,
        };
        let depth = self.pending.len() as u64;
        self.pending[(tick % depth) as usize][i] = v;
        let delay = spec.command_delay_ticks as u64;
        if delay > tick {
            return None;
        }
        self.pending[((tick - delay) % depth) as usize][i]
    }
}

fn limit_range(s: &mut Sensing, range: f64) {
    if s.has_obstacle != 0 && s.obstacle.distance > range {
        s.has_obstacle = 0;
    }
    let x = s.position;
    let keep = s
        .neighbours()
        .iter()
        .take_while(|p| p.distance(x) <= range)
        .count();
    s.neighbour_count = keep as u32;
}

fn jitter(p: Point2, sigma: f64, rng: &mut SplitMix64) -> Point2 {
    Point2::new(p.x + sigma * rng.gaussian(), p.y + sigma * rng.gaussian())
}

/// Noise on every sensed position; the obstacle's distance and normal follow from the noisy
/// points (their sign, inside or out, is kept).
fn perturb(s: &mut Sensing, sigma: f64, rng: &mut SplitMix64) {
    s.position = jitter(s.position, sigma, rng);
    if s.has_obstacle != 0 {
        let p = jitter(s.obstacle.point, sigma, rng);
        let (dx, dy) = (s.position.x - p.x, s.position.y - p.y);
        let d = dx.hypot(dy);
        if d > 1e-9 {
            let sign = if s.obstacle.distance < 0.0 { -1.0 } else { 1.0 };
            s.obstacle.normal = Point2::new(sign * dx / d, sign * dy / d);
            s.obstacle.distance = sign * d;
        }
        s.obstacle.point = p;
    }
    let n = (s.neighbour_count as usize).min(MAX_NEIGHBOURS);
    for q in &mut s.neighbours[..n] {
        *q = jitter(*q, sigma, rng);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensing(tick: u64, x: f64) -> Sensing {
        Sensing {
            tick,
            position: Point2::new(x, 0.0),
            ..Sensing::default()
        }
    }

    #[test]
    fn sensing_delay_delivers_old_content_under_the_current_tick() {
        let mut inj = Injector::new(
            vec![FaultSpec {
                sensing_delay_ticks: 2,
                ..FaultSpec::default()
            }],
            1,
        );
        let mut out = [Sensing::default()];
        for t in 0..5u64 {
            inj.sensing(t, &[sensing(t, t as f64)], &mut out);
            assert_eq!(out[0].tick, t);
            assert_eq!(out[0].position.x, t.saturating_sub(2) as f64);
        }
    }

    #[test]
    fn command_delay_and_drops() {
        let mut inj = Injector::new(
            vec![FaultSpec {
                command_delay_ticks: 1,
                ..FaultSpec::default()
            }],
            1,
        );
        assert_eq!(inj.command(0, 0, Some(Point2::new(1.0, 0.0))), None);
        assert_eq!(
            inj.command(0, 1, Some(Point2::new(2.0, 0.0))),
            Some(Point2::new(1.0, 0.0))
        );
        let mut all = Injector::new(
            vec![FaultSpec {
                drop: 1.0,
                ..FaultSpec::default()
            }],
            1,
        );
        for t in 0..10 {
            assert_eq!(all.command(0, t, Some(Point2::new(1.0, 0.0))), None);
        }
        assert_eq!(all.dropped[0], 10);
        let mut half = Injector::new(
            vec![FaultSpec {
                drop: 0.5,
                ..FaultSpec::default()
            }],
            3,
        );
        let kept = (0..2000)
            .filter(|&t| half.command(0, t, Some(Point2::ZERO)).is_some())
            .count();
        assert!((900..1100).contains(&kept), "{kept}");
    }

    #[test]
    fn noise_is_seeded_and_range_limits() {
        let spec = FaultSpec {
            noise: 0.2,
            sensing_range: Some(1.0),
            ..FaultSpec::default()
        };
        let mut s = sensing(0, 5.0);
        s.neighbours[0] = Point2::new(5.5, 0.0);
        s.neighbours[1] = Point2::new(7.0, 0.0);
        s.neighbour_count = 2;
        let run = |seed| {
            let mut inj = Injector::new(vec![spec], seed);
            let mut out = [Sensing::default()];
            inj.sensing(0, &[s], &mut out);
            out[0]
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1).position, run(2).position);
        assert_eq!(
            run(1).neighbour_count,
            1,
            "the robot 2.0 away is beyond range 1.0"
        );
        let none = Injector::new(vec![FaultSpec::default()], 1);
        assert!(!none.active());
    }
}
