//! Fault injection for decentralisation and latency experiments: sensing and command delays
//! in ticks (fixed, or drawn from a distribution with a correlation, with a reordering rule),
//! extra wall-clock delay in realtime runs, lost sensing and commands (independent with a
//! correlation, or Gilbert-Elliott bursts), holding the last command under a watchdog,
//! Gaussian noise on sensed positions, detection misses and per-robot sensing ranges. Every
//! draw is made in the world server from per-robot streams of the scenario seed, so lockstep
//! runs stay reproducible and agree across transports. A robot whose faults are all fixed
//! delays, independent drops and noise goes through the delay lines of old, draw for draw.

use super::channel::Channel;
use super::fault_models::{DelayProcess, LossProcess};
use crate::rng::SplitMix64;
use crate::scenario::{FaultSchedule, OnCommandLoss};
use shared_types::{MAX_NEIGHBOURS, Point2, Sensing};

pub use crate::scenario::FaultSpec;

const NOISE_STREAM: u64 = 0x6e6f_6973_6500_0000;
const DROP_STREAM: u64 = 0x6472_6f70_0000_0000;
const SENSING_DELAY_STREAM: u64 = 0x7364_656c_6179_0000;
const COMMAND_DELAY_STREAM: u64 = 0x6364_656c_6179_0000;
const SENSING_LOSS_STREAM: u64 = 0x736c_6f73_7300_0000;
const MISS_STREAM: u64 = 0x6d69_7373_0000_0000;
const SCHEDULE_STREAM: u64 = 0x7363_6865_6400_0000;

/// A robot's sensing link when its sensing is jittered or lost.
struct SensingLink {
    channel: Channel<Sensing>,
    delay: DelayProcess,
    loss: Option<LossProcess>,
    /// What the robot gets before anything has arrived: the first sensing (as a fixed delay
    /// line gives it).
    first: Option<Sensing>,
}

impl SensingLink {
    fn new(spec: &FaultSpec, seed: u64, i: u64) -> Self {
        let delay = DelayProcess::new(
            spec.sensing_delay_ticks,
            spec.sensing_jitter_ticks,
            spec.sensing_delay_correlation,
            spec.sensing_delay_distribution,
            SplitMix64::stream(seed, SENSING_DELAY_STREAM ^ i),
        );
        Self {
            channel: Channel::new(delay.max_ticks(), spec.reorder),
            loss: spec
                .sensing_loss()
                .map(|c| LossProcess::new(c, SplitMix64::stream(seed, SENSING_LOSS_STREAM ^ i))),
            delay,
            first: None,
        }
    }

    fn deliver(&mut self, tick: u64, s: Sensing) -> Sensing {
        let first = *self.first.get_or_insert(s);
        let delay = self.delay.next_ticks();
        let lost = self.loss.as_mut().is_some_and(LossProcess::lost);
        self.channel
            .step(tick, s, (!lost).then_some(delay))
            .map_or(first, |r| r.msg)
    }
}

/// A robot's command link when its commands are jittered, lost in bursts or held.
struct CommandLink {
    channel: Channel<Option<Point2>>,
    delay: DelayProcess,
    loss: Option<LossProcess>,
    hold: OnCommandLoss,
    /// `hold-last`: ticks a command is held after the last fresh one.
    timeout_ticks: u64,
    last_fresh: Option<u64>,
}

impl CommandLink {
    fn new(spec: &FaultSpec, seed: u64, i: u64, dt: f64) -> Self {
        let delay = DelayProcess::new(
            spec.command_delay_ticks,
            spec.command_jitter_ticks,
            spec.command_delay_correlation,
            spec.command_delay_distribution,
            SplitMix64::stream(seed, COMMAND_DELAY_STREAM ^ i),
        );
        Self {
            channel: Channel::new(delay.max_ticks(), spec.reorder),
            loss: spec
                .command_loss()
                .map(|c| LossProcess::new(c, SplitMix64::stream(seed, DROP_STREAM ^ i))),
            delay,
            hold: spec.on_command_loss,
            timeout_ticks: (spec.command_timeout_ms / 1000.0 / dt + 1e-9).floor() as u64,
            last_fresh: None,
        }
    }

    /// The velocity to move with at `tick`; counts a lost command in `dropped`. `scheduled`:
    /// the fault schedule lost this one (the link's own loss is drawn all the same).
    fn apply(
        &mut self,
        tick: u64,
        v: Option<Point2>,
        scheduled: bool,
        dropped: &mut u64,
    ) -> Option<Point2> {
        let delay = self.delay.next_ticks();
        let lost = self.loss.as_mut().is_some_and(LossProcess::lost) | scheduled;
        if lost && v.is_some() {
            *dropped += 1;
        }
        match self.channel.step(tick, v, (!lost).then_some(delay)) {
            Some(r) if r.fresh => {
                self.last_fresh = Some(tick);
                r.msg
            }
            Some(r)
                if self.hold == OnCommandLoss::HoldLast
                    && self
                        .last_fresh
                        .is_some_and(|t| tick - t <= self.timeout_ticks) =>
            {
                r.msg
            }
            _ => None,
        }
    }
}

/// `control_period_ticks`: the robot's decisions as the world samples them. On a decision
/// tick (`tick % period == 0`, the same phase for every robot) the agent's answer becomes the
/// robot's decision; on the ticks between, the world re-applies that decision and discards
/// the agent's answer. The held decision then goes through the command faults like any
/// command, as from a robot whose radio repeats its last decision every tick. The agent is
/// still sent sensing and answers every tick, so a controller's own memory (follow-wall,
/// ORCA's last velocity) advances every tick: asking an agent only every k ticks would need
/// the transports to skip robots in a lockstep exchange.
#[derive(Debug, Clone, Copy)]
struct ControlHold {
    period: u64,
    decision: Option<Point2>,
}

impl ControlHold {
    fn sample(&mut self, tick: u64, v: Option<Point2>) -> Option<Point2> {
        if tick.is_multiple_of(self.period) {
            self.decision = v;
        }
        self.decision
    }
}

/// Applies the faults of every robot, tick by tick. Without faults it is a no-op.
pub struct Injector {
    specs: Vec<FaultSpec>,
    noise: Vec<SplitMix64>,
    drops: Vec<SplitMix64>,
    /// Past sensings, `history[k % depth][robot]`.
    history: Vec<Vec<Sensing>>,
    /// Past velocities, `pending[k % depth][robot]`.
    pending: Vec<Vec<Option<Point2>>>,
    sensing_links: Vec<Option<SensingLink>>,
    command_links: Vec<Option<CommandLink>>,
    holds: Vec<Option<ControlHold>>,
    misses: Vec<SplitMix64>,
    /// `[[faults.schedule]]`, with one stream per robot for its drops (no draws without it).
    schedule: FaultSchedule,
    scheduled: Vec<SplitMix64>,
    pub dropped: Vec<u64>,
    active: bool,
}

impl Injector {
    /// `dt`: the tick length, for the `hold-last` watchdog.
    pub fn new(specs: Vec<FaultSpec>, seed: u64, dt: f64) -> Self {
        Self::scheduled(specs, FaultSchedule::default(), seed, dt)
    }

    /// [`Self::new`] with faults that change during the run (`[[faults.schedule]]`).
    pub fn scheduled(specs: Vec<FaultSpec>, schedule: FaultSchedule, seed: u64, dt: f64) -> Self {
        let n = specs.len();
        let active = specs.iter().any(|s| !s.is_none()) || !schedule.is_empty();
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
            sensing_links: specs
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    s.sensing_is_jittered_or_lossy()
                        .then(|| SensingLink::new(s, seed, i as u64))
                })
                .collect(),
            command_links: specs
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    s.command_needs_channel()
                        .then(|| CommandLink::new(s, seed, i as u64, dt))
                })
                .collect(),
            holds: specs
                .iter()
                .map(|s| {
                    (s.control_period_ticks > 1).then_some(ControlHold {
                        period: s.control_period_ticks as u64,
                        decision: None,
                    })
                })
                .collect(),
            misses: (0..n as u64)
                .map(|i| SplitMix64::stream(seed, MISS_STREAM ^ i))
                .collect(),
            scheduled: if schedule.is_empty() {
                Vec::new()
            } else {
                (0..n as u64)
                    .map(|i| SplitMix64::stream(seed, SCHEDULE_STREAM ^ i))
                    .collect()
            },
            schedule,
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
            if spec.neighbour_miss > 0.0 || spec.obstacle_miss > 0.0 {
                miss(&mut s, &spec, &mut self.misses[i]);
            }
            if spec.noise > 0.0 {
                perturb(&mut s, spec.noise, &mut self.noise[i]);
            }
            let delivered = match &mut self.sensing_links[i] {
                Some(link) => link.deliver(tick, s),
                None => {
                    self.history[slot][i] = s;
                    let delay = (spec.sensing_delay_ticks as u64).min(tick);
                    self.history[((tick - delay) % depth) as usize][i]
                }
            };
            let o = &mut out[i];
            *o = delivered;
            o.tick = truth[i].tick;
            o.sim_time = truth[i].sim_time;
        }
    }

    /// The velocity robot `i` moves with at `tick`, given what its command says now: held
    /// between decisions ([`ControlHold`]), dropped with the robot's drop probability (and
    /// the schedule's, [`Self::scheduled_loss`]) and delayed by its command delay. `None`:
    /// the robot holds still this tick.
    pub fn command(&mut self, i: usize, tick: u64, v: Option<Point2>) -> Option<Point2> {
        if !self.active {
            return v;
        }
        let v = match &mut self.holds[i] {
            Some(hold) => hold.sample(tick, v),
            None => v,
        };
        let scheduled = self.scheduled_loss(i, tick);
        if let Some(link) = &mut self.command_links[i] {
            return link.apply(tick, v, scheduled, &mut self.dropped[i]);
        }
        let spec = self.specs[i];
        // One draw per tick whatever happens, so streams stay aligned across variants.
        let draw = self.drops[i].next_f64();
        let v = match v {
            Some(_) if draw < spec.drop || scheduled => {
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

impl Injector {
    /// Whether the fault schedule drops robot `i`'s command of `tick`: one draw of the
    /// robot's schedule stream every tick, inside a window or not, so where the windows lie
    /// changes no other draw; no draw at all without a schedule (runs without one are drawn
    /// as before).
    fn scheduled_loss(&mut self, i: usize, tick: u64) -> bool {
        let Some(rng) = self.scheduled.get_mut(i) else {
            return false;
        };
        rng.next_f64() < self.schedule.drop_at(tick)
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

/// Detection misses: one draw for the obstacle point and one per neighbour slot every tick
/// (a fixed count, so the stream does not depend on what is sensed).
fn miss(s: &mut Sensing, spec: &FaultSpec, rng: &mut SplitMix64) {
    if rng.next_f64() < spec.obstacle_miss {
        s.has_obstacle = 0;
    }
    let n = (s.neighbour_count as usize).min(MAX_NEIGHBOURS);
    let mut kept = 0;
    for k in 0..MAX_NEIGHBOURS {
        let seen = rng.next_f64() >= spec.neighbour_miss;
        if k < n && seen {
            s.neighbours[kept] = s.neighbours[k];
            s.neighbour_velocities[kept] = s.neighbour_velocities[k];
            kept += 1;
        }
    }
    s.neighbour_count = kept as u32;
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
            0.01,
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
            0.01,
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
            0.01,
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
            0.01,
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
            let mut inj = Injector::new(vec![spec], seed, 0.01);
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
        let none = Injector::new(vec![FaultSpec::default()], 1, 0.01);
        assert!(!none.active());
    }

    fn spec(f: impl FnOnce(&mut FaultSpec)) -> FaultSpec {
        let mut s = FaultSpec::default();
        f(&mut s);
        s
    }

    /// Hold-last keeps the last command through lost ones for `command_timeout_ms` (50 ms
    /// at dt 0.01: 5 ticks), then stops; stop stands still at once.
    #[test]
    fn hold_last_holds_until_the_watchdog() {
        let lossy = |hold| {
            spec(|s| {
                s.command_ge_p = 1.0; // bad from the first tick...
                s.command_ge_r = 0.0; // ...for ever (validation refuses this; fine here)
                s.command_ge_loss_bad = 1.0;
                s.on_command_loss = hold;
                s.command_timeout_ms = 50.0;
            })
        };
        // Fresh at tick 0 only: a chain bad from tick 0 loses everything, so start clean.
        let mut inj = Injector::new(vec![lossy(OnCommandLoss::HoldLast)], 1, 0.01);
        inj.command_links[0].as_mut().unwrap().loss = None;
        let v = Some(Point2::new(1.0, 0.0));
        assert_eq!(inj.command(0, 0, v), v);
        inj.command_links[0].as_mut().unwrap().loss = Some(LossProcess::new(
            lossy(OnCommandLoss::HoldLast).command_loss().unwrap(),
            SplitMix64::new(1),
        ));
        let held: Vec<bool> = (1..10)
            .map(|t| inj.command(0, t, Some(Point2::ZERO)).is_some())
            .collect();
        assert_eq!(
            held,
            [true, true, true, true, true, false, false, false, false]
        );
        assert_eq!(inj.dropped[0], 9);
        let mut stop = Injector::new(vec![lossy(OnCommandLoss::Stop)], 1, 0.01);
        assert!((0..10).all(|t| stop.command(0, t, v).is_none()));
    }

    /// Through the injector: Gilbert-Elliott command loss (p 0.02, r 0.2: rate 0.0909, mean
    /// burst 5) and jittered sensing delay (normal, 20 ticks, jitter 4) over 100,000 ticks.
    #[test]
    fn injector_applies_burst_loss_and_jittered_delay_as_stated() {
        let f = spec(|s| {
            s.command_ge_p = 0.02;
            s.command_ge_r = 0.2;
            s.sensing_delay_ticks = 20;
            s.sensing_jitter_ticks = 4.0;
            s.sensing_delay_distribution = crate::scenario::DelayDistribution::Normal;
            s.reorder = crate::scenario::Reorder::Deliver;
        });
        let mut inj = Injector::new(vec![f], 5, 0.01);
        let ticks = 100_000u64;
        let mut lost = Vec::new();
        let mut age = Vec::new();
        let mut out = [Sensing::default()];
        for t in 0..ticks {
            lost.push(inj.command(0, t, Some(Point2::ZERO)).is_none());
            inj.sensing(t, &[sensing(t, t as f64)], &mut out);
            age.push(t as f64 - out[0].position.x);
        }
        let rate = lost.iter().filter(|&&l| l).count() as f64 / ticks as f64;
        let bursts = lost.windows(2).filter(|w| w[0] && !w[1]).count() as f64;
        let burst = lost.iter().filter(|&&l| l).count() as f64 / bursts;
        assert!((rate - 0.02 / 0.22).abs() < 0.01, "rate {rate}");
        assert!((burst - 5.0).abs() < 0.25, "burst {burst}");
        assert_eq!(inj.dropped[0] as usize, lost.iter().filter(|&&l| l).count());
        // The age of what the robot holds is not exactly the drawn delay (a tick without an
        // arrival ages it, two arrivals keep the newer: the draws themselves are measured in
        // `fault_models`), but it centres on the mean delay and spreads with the jitter.
        let seen = &age[100..];
        let mean = seen.iter().sum::<f64>() / seen.len() as f64;
        let sd = (seen.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / seen.len() as f64).sqrt();
        assert!((mean - 20.0).abs() < 1.0, "mean age {mean}");
        assert!((2.0..5.0).contains(&sd), "age sd {sd}");
    }

    /// A control period of 3: the answers of ticks 0, 3, 6 are applied, each for three
    /// ticks; a period of 1 applies every answer.
    #[test]
    fn control_period_holds_each_decision_for_its_ticks() {
        let mut inj = Injector::new(vec![spec(|s| s.control_period_ticks = 3)], 1, 0.01);
        assert!(inj.active());
        let moved: Vec<f64> = (0..8u64)
            .map(|t| {
                inj.command(0, t, Some(Point2::new(t as f64, 0.0)))
                    .unwrap()
                    .x
            })
            .collect();
        assert_eq!(moved, [0.0, 0.0, 0.0, 3.0, 3.0, 3.0, 6.0, 6.0]);
        // An invalid answer on a decision tick is held as standing still.
        assert_eq!(inj.command(0, 9, None), None);
        assert_eq!(inj.command(0, 10, Some(Point2::new(1.0, 0.0))), None);
        let mut every = Injector::new(vec![spec(|s| s.control_period_ticks = 1)], 1, 0.01);
        assert!(!every.active(), "the default period is no fault");
        assert_eq!(
            every.command(0, 1, Some(Point2::new(1.0, 0.0))),
            Some(Point2::new(1.0, 0.0))
        );
    }

    /// Misses: each neighbour kept with 1 - neighbour_miss, the obstacle with 1 - obstacle_miss.
    #[test]
    fn detection_misses_at_their_rates() {
        let f = spec(|s| {
            s.neighbour_miss = 0.25;
            s.obstacle_miss = 0.1;
        });
        let mut inj = Injector::new(vec![f], 2, 0.01);
        let mut s = sensing(0, 0.0);
        s.neighbour_count = 4;
        for k in 0..4 {
            s.neighbours[k] = Point2::new(k as f64 + 1.0, 0.0);
        }
        s.has_obstacle = 1;
        let mut out = [Sensing::default()];
        let (mut seen, mut obstacle) = (0u64, 0u64);
        let ticks = 50_000;
        for t in 0..ticks {
            inj.sensing(t, &[s], &mut out);
            seen += out[0].neighbour_count as u64;
            obstacle += out[0].has_obstacle as u64;
            let xs: Vec<f64> = out[0].neighbours().iter().map(|p| p.x).collect();
            assert!(xs.windows(2).all(|w| w[0] < w[1]), "order kept");
        }
        let kept = seen as f64 / (4 * ticks) as f64;
        assert!((kept - 0.75).abs() < 0.01, "{kept}");
        assert!((obstacle as f64 / ticks as f64 - 0.9).abs() < 0.01);
    }

    /// `[[faults.schedule]]` with `drop = 0.5` for 100 ticks every 1,000: about half the
    /// commands inside the windows are dropped and none outside, on the plain path and on
    /// the channel path (`hold-last`), every drop counted; no schedule draws nothing.
    #[test]
    fn a_scheduled_window_drops_at_its_rate_inside_and_never_outside() {
        use crate::scenario::ScheduledDrop;
        let schedule = FaultSchedule(vec![ScheduledDrop {
            from_tick: 500,
            for_ticks: 100,
            every_ticks: Some(1000),
            drop: 0.5,
        }]);
        for base in [
            FaultSpec::default(),
            spec(|s| s.on_command_loss = OnCommandLoss::HoldLast),
        ] {
            let mut inj = Injector::scheduled(vec![base], schedule.clone(), 7, 0.01);
            let (mut inside, mut lost_inside, mut lost_outside) = (0u64, 0u64, 0u64);
            for t in 0..20_000u64 {
                let before = inj.dropped[0];
                inj.command(0, t, Some(Point2::new(1.0, 0.0)));
                let lost = inj.dropped[0] - before;
                if schedule.drop_at(t) > 0.0 {
                    inside += 1;
                    lost_inside += lost;
                } else {
                    lost_outside += lost;
                }
            }
            assert_eq!(inside, 2000, "20 windows of 100 ticks");
            let rate = lost_inside as f64 / inside as f64;
            assert!((rate - 0.5).abs() < 0.04, "{base:?}: {rate}");
            assert_eq!(lost_outside, 0, "{base:?}");
            assert_eq!(inj.dropped[0], lost_inside);
        }
        let plain = Injector::new(vec![FaultSpec::default()], 7, 0.01);
        assert!(!plain.active() && plain.scheduled.is_empty());
    }
}
