//! The stateful random processes behind the netem-grade faults: a delay drawn each tick from
//! its distribution with a correlation between consecutive draws, and a loss chain stepped
//! each tick. Both take their draws from a stream of the scenario seed, a fixed number per
//! tick whatever the outcome, so streams stay aligned across parameter values.

use crate::rng::SplitMix64;
use crate::scenario::{DelayDistribution, LossChain};

/// Pareto shape used for `pareto` delays: 3, the smallest integer with a finite variance.
const PARETO_SHAPE: f64 = 3.0;
/// A jittered delay is clamped at mean + this many jitters (bounds the memory per robot).
pub const JITTER_SPAN: f64 = 10.0;

/// Delays drawn around `mean` ticks. Correlation is carried by a latent standard normal that
/// follows `z' = rho z + sqrt(1 - rho^2) e` (so every draw keeps the stated distribution,
/// unlike netem's blend of uniforms, which narrows it) and mapped through the normal CDF onto
/// the distribution (a Gaussian copula).
#[derive(Debug, Clone)]
pub struct DelayProcess {
    mean: f64,
    jitter: f64,
    rho: f64,
    dist: DelayDistribution,
    z: Option<f64>,
    rng: SplitMix64,
}

impl DelayProcess {
    pub fn new(mean: u32, jitter: f64, rho: f64, dist: DelayDistribution, rng: SplitMix64) -> Self {
        Self {
            mean: mean as f64,
            jitter,
            rho,
            dist,
            z: None,
            rng,
        }
    }

    /// The longest delay this process can return.
    pub fn max_ticks(&self) -> u64 {
        (self.mean + JITTER_SPAN * self.jitter).ceil() as u64
    }

    /// The next delay in whole ticks (rounded to nearest, at least 0, at most `max_ticks`).
    pub fn next_ticks(&mut self) -> u64 {
        let d = self.next_real();
        (d.round().max(0.0) as u64).min(self.max_ticks())
    }

    /// The next delay before rounding (at least 0).
    pub fn next_real(&mut self) -> f64 {
        let e = self.rng.gaussian();
        let z = match self.z {
            Some(z) => self.rho * z + (1.0 - self.rho * self.rho).sqrt() * e,
            None => e,
        };
        self.z = Some(z);
        let (m, j) = (self.mean, self.jitter);
        let d = match self.dist {
            DelayDistribution::Normal => m + j * z,
            DelayDistribution::Uniform => m + j * (2.0 * normal_cdf(z) - 1.0),
            DelayDistribution::Pareto => {
                let a = PARETO_SHAPE;
                // Pareto(a, scale 1): mean a/(a-1), sd sqrt(a)/((a-1) sqrt(a-2)).
                let x = (1.0 - normal_cdf(z)).max(1e-300).powf(-1.0 / a);
                let (pm, ps) = (a / (a - 1.0), a.sqrt() / ((a - 1.0) * (a - 2.0).sqrt()));
                m + j * (x - pm) / ps
            }
        };
        d.max(0.0)
    }
}

/// The standard normal CDF through erfc (Abramowitz and Stegun 7.1.26, error below 1.5e-7).
fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-x * x).exp();
    if z >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// A [`LossChain`] being stepped: one draw a tick for the simple chain (the state is the
/// outcome), two for a general Gilbert-Elliott chain.
#[derive(Debug, Clone)]
pub struct LossProcess {
    chain: LossChain,
    bad: bool,
    rng: SplitMix64,
}

impl LossProcess {
    pub fn new(chain: LossChain, rng: SplitMix64) -> Self {
        Self {
            chain,
            bad: false,
            rng,
        }
    }

    /// Steps the chain one tick: is this tick's message lost?
    pub fn lost(&mut self) -> bool {
        let c = self.chain;
        let u = self.rng.next_f64();
        // Below "stays or turns bad": the uncorrelated chain is then `u < rate` from either state.
        self.bad = u < if self.bad { 1.0 - c.r } else { c.p };
        if c.is_simple() {
            return self.bad;
        }
        let loss = if self.bad { c.loss_bad } else { c.loss_good };
        self.rng.next_f64() < loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
        (m, v.sqrt())
    }

    /// Mean and standard deviation of every distribution within 3% of the stated ones
    /// (delay 40 ticks, jitter 8: far enough from 0 that truncation does not matter), with
    /// and without correlation, over 200,000 ticks; consecutive draws correlate as asked.
    #[test]
    fn delays_have_the_stated_mean_jitter_and_correlation() {
        for dist in [
            DelayDistribution::Uniform,
            DelayDistribution::Normal,
            DelayDistribution::Pareto,
        ] {
            for rho in [0.0, 0.6] {
                let mut d = DelayProcess::new(40, 8.0, rho, dist, SplitMix64::new(7));
                let xs: Vec<f64> = (0..200_000).map(|_| d.next_ticks() as f64).collect();
                let (m, sd) = stats(&xs);
                assert!((m - 40.0).abs() < 0.3, "{dist} rho {rho}: mean {m}");
                if dist == DelayDistribution::Pareto {
                    // Pareto(3) has no fourth moment and the clamp at 10 jitters takes part of
                    // its variance: check its spread by the interquartile range instead.
                    let mut d = DelayProcess::new(40, 8.0, rho, dist, SplitMix64::new(7));
                    let mut xs: Vec<f64> = (0..200_000).map(|_| d.next_real()).collect();
                    xs.sort_by(f64::total_cmp);
                    let iqr = xs[150_000] - xs[50_000];
                    let want = (0.25f64.powf(-1.0 / 3.0) - 0.75f64.powf(-1.0 / 3.0)) * 8.0
                        / 0.75f64.sqrt();
                    assert!(
                        (iqr - want).abs() < 0.03 * want,
                        "pareto rho {rho}: iqr {iqr} vs {want}"
                    );
                    continue;
                }
                // Uniform's jitter is a half-width: sd = jitter / sqrt(3). Rounding adds 1/12.
                let want_sd = match dist {
                    DelayDistribution::Uniform => 8.0 / 3f64.sqrt(),
                    _ => 8.0,
                };
                let want_sd = (want_sd * want_sd + 1.0 / 12.0).sqrt();
                assert!(
                    (sd - want_sd).abs() < 0.03 * want_sd,
                    "{dist} rho {rho}: sd {sd} vs {want_sd}"
                );
                let lag1 = xs.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>()
                    / (xs.len() - 1) as f64
                    / (sd * sd);
                // Normal: rho itself; uniform through the copula: (6/pi) asin(rho/2).
                let want = match dist {
                    DelayDistribution::Uniform => 6.0 / std::f64::consts::PI * (rho / 2.0).asin(),
                    _ => rho,
                };
                assert!(
                    (lag1 - want).abs() < 0.03,
                    "{dist} rho {rho}: lag-1 correlation {lag1} vs {want}"
                );
            }
        }
    }

    #[test]
    fn normal_truncates_at_zero_and_pareto_has_a_right_tail() {
        let mut d = DelayProcess::new(2, 4.0, 0.0, DelayDistribution::Normal, SplitMix64::new(1));
        assert!((0..10_000).all(|_| d.next_real() >= 0.0));
        let mut p = DelayProcess::new(40, 8.0, 0.0, DelayDistribution::Pareto, SplitMix64::new(1));
        let xs: Vec<f64> = (0..100_000).map(|_| p.next_real()).collect();
        let below = xs.iter().filter(|&&x| x < 40.0).count() as f64 / xs.len() as f64;
        // Pareto(3): P(X < mean 1.5) = 1 - 1.5^-3 = 0.704.
        assert!((below - 0.704).abs() < 0.01, "{below}");
        assert!(xs.iter().all(|&x| x >= 40.0 - 8.0 * 0.5 / 0.866 - 1e-9));
    }

    fn bursts(lost: &[bool]) -> f64 {
        let runs = lost.windows(2).filter(|w| w[0] && !w[1]).count();
        lost.iter().filter(|&&l| l).count() as f64 / runs as f64
    }

    /// Loss rate within 0.01 and mean burst within 5% of the chain's long-run figures over
    /// 400,000 ticks: independent, correlated, Gilbert and a lossy-good Gilbert-Elliott chain.
    #[test]
    fn loss_has_the_stated_rate_and_burst_length() {
        let chains = [
            LossChain::correlated(0.1, 0.0),
            LossChain::correlated(0.3, 0.5),
            LossChain {
                p: 0.0222,
                r: 0.2,
                loss_bad: 1.0,
                loss_good: 0.0,
            },
            LossChain {
                p: 0.05,
                r: 0.3,
                loss_bad: 0.7,
                loss_good: 0.02,
            },
        ];
        for c in chains {
            let mut l = LossProcess::new(c, SplitMix64::new(11));
            let lost: Vec<bool> = (0..400_000).map(|_| l.lost()).collect();
            let rate = lost.iter().filter(|&&x| x).count() as f64 / lost.len() as f64;
            assert!((rate - c.loss_rate()).abs() < 0.01, "{c:?}: rate {rate}");
            let want = c.mean_burst().unwrap();
            let got = bursts(&lost);
            assert!(
                (got - want).abs() < 0.05 * want,
                "{c:?}: burst {got} vs {want}"
            );
        }
    }

    #[test]
    fn uncorrelated_loss_is_the_old_single_draw() {
        let mut l = LossProcess::new(LossChain::correlated(0.2, 0.0), SplitMix64::new(3));
        let mut r = SplitMix64::new(3);
        assert!((0..1000).all(|_| l.lost() == (r.next_f64() < 0.2)));
    }
}
