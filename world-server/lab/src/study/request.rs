//! The study's command line and its [`Manifest`]: the flags that decide its runs, kept in
//! the output folder so a resumed study is known to be the same study.

use crate::benchmark::Variant;
use crate::maps::families::Family;
use rendezvous_engine::scenario::{OnCommandLoss, Overrides};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `world-server study ...`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum StudyCommand {
    /// Strict success, contacts and time to consensus of each controller over sensing delay x
    /// command loss, on seeded maps of map families (resumable: rerun to continue).
    Robustness(RobustnessArgs),
}

/// How one `--loss` number becomes a loss model of the commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LossModel {
    /// Each command lost independently with probability L (`drop = L`).
    Bernoulli,
    /// Gilbert-Elliott bursts with long-run loss rate L and a mean burst of `--burst-ticks`
    /// B: `r = 1/B`, `p = r L / (1 - L)`, every command lost in the bad state, none in the
    /// good (netem `gemodel p r 1 0`).
    Gemodel,
}

impl LossModel {
    /// Sets the command-loss overrides of loss rate `l` (0: no loss at all).
    pub fn apply(self, l: f64, burst_ticks: f64, ov: &mut Overrides) {
        if l <= 0.0 {
            return;
        }
        match self {
            LossModel::Bernoulli => ov.drop = Some(l),
            LossModel::Gemodel => {
                let (p, r) = gemodel(l, burst_ticks);
                ov.command_ge_p = Some(p);
                ov.command_ge_r = Some(r);
                ov.command_ge_loss_bad = Some(1.0);
                ov.command_ge_loss_good = Some(0.0);
            }
        }
    }

    /// As the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            LossModel::Bernoulli => "bernoulli",
            LossModel::Gemodel => "gemodel",
        }
    }

    /// One line on what a loss number means under this model (printed by the study).
    pub fn meaning(self, burst_ticks: f64) -> String {
        match self {
            LossModel::Bernoulli => {
                "--loss L: each command lost independently with probability L".into()
            }
            LossModel::Gemodel => format!(
                "--loss L (gemodel): Gilbert-Elliott command loss with long-run rate L and mean burst {burst_ticks} ticks: r = 1/{burst_ticks}, p = r L/(1-L), loss 1 in the bad state, 0 in the good"
            ),
        }
    }

    /// The largest rate the model can give (`p` at most 1).
    fn max_rate(self, burst_ticks: f64) -> f64 {
        match self {
            LossModel::Bernoulli => 1.0,
            LossModel::Gemodel => 1.0 / (1.0 + 1.0 / burst_ticks),
        }
    }
}

/// Gilbert-Elliott `(p, r)` for long-run loss rate `l` and mean burst `b` ticks.
pub fn gemodel(l: f64, b: f64) -> (f64, f64) {
    let r = 1.0 / b;
    (r * l / (1.0 - l), r)
}

/// The study's flags.
#[derive(clap::Args, Debug, Clone)]
pub struct RobustnessArgs {
    /// Map families, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "open,clutter,crowd")]
    pub families: Vec<Family>,
    /// Controller variants (`kind` or `kind:circulation`), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "robust-nsb,cbf,orca,modified-nsb"
    )]
    pub controllers: Vec<String>,
    /// Sensing delays in simulated ms (whole ticks of the maps' dt), comma-separated: the
    /// heatmaps' columns.
    #[arg(long, value_delimiter = ',', default_value = "0,20,50,100,200")]
    pub sensing_delay_ms: Vec<f64>,
    /// Jitter of every non-zero sensing delay in ms (normal, truncated at 0); 0: fixed delays.
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// Long-run command loss rates, comma-separated: the heatmaps' rows.
    #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.3,0.5")]
    pub loss: Vec<f64>,
    /// What a `--loss` number means.
    #[arg(long, value_enum, default_value_t = LossModel::Gemodel)]
    pub loss_model: LossModel,
    /// Mean burst of the gemodel loss, in ticks.
    #[arg(long, default_value_t = 5.0)]
    pub burst_ticks: f64,
    /// What a robot does without a fresh command.
    #[arg(long, value_enum, default_value_t = OnCommandLoss::HoldLast)]
    pub on_command_loss: OnCommandLoss,
    /// The hold-last watchdog in simulated ms.
    #[arg(long, default_value_t = 200.0)]
    pub command_timeout_ms: f64,
    /// Maps per family.
    #[arg(long, default_value_t = 20)]
    pub count: u64,
    /// Map seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Simulated seconds of every run (default: each family's own).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Runs at once (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Output folder; a folder holding a study with the same flags is continued.
    #[arg(long, default_value = "study")]
    pub out: PathBuf,
}

/// What decides a study's runs (the flags without `--jobs`, `--quiet` and `--out`), stored as
/// `manifest.json` in its folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    #[serde(with = "family_names")]
    pub families: Vec<Family>,
    pub controllers: Vec<String>,
    pub sensing_delay_ms: Vec<f64>,
    pub jitter_ms: f64,
    pub loss: Vec<f64>,
    pub loss_model: LossModel,
    pub burst_ticks: f64,
    pub on_command_loss: OnCommandLoss,
    pub command_timeout_ms: f64,
    pub count: u64,
    pub seed: u64,
    pub duration: Option<f64>,
}

impl From<&RobustnessArgs> for Manifest {
    fn from(a: &RobustnessArgs) -> Self {
        Self {
            families: dedup(&a.families),
            controllers: dedup(&a.controllers),
            sensing_delay_ms: a.sensing_delay_ms.clone(),
            jitter_ms: a.jitter_ms,
            loss: a.loss.clone(),
            loss_model: a.loss_model,
            burst_ticks: a.burst_ticks,
            on_command_loss: a.on_command_loss,
            command_timeout_ms: a.command_timeout_ms,
            count: a.count,
            seed: a.seed,
            duration: a.duration,
        }
    }
}

fn dedup<T: PartialEq + Clone>(v: &[T]) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(v.len());
    for x in v {
        if !out.contains(x) {
            out.push(x.clone());
        }
    }
    out
}

impl Manifest {
    /// Controller `k` as a variant.
    pub fn variant(&self, k: usize) -> Result<Variant, String> {
        Variant::parse(&self.controllers[k])
    }

    /// The checks the maps' validation cannot make (the fault values themselves are
    /// validated with each scenario, which names the flag).
    pub fn check(&self) -> Result<(), String> {
        let empty =
            |name: &str, n: usize| (n == 0).then(|| format!("--{name} needs at least one value"));
        let first_empty = [
            empty("families", self.families.len()),
            empty("controllers", self.controllers.len()),
            empty("sensing-delay-ms", self.sensing_delay_ms.len()),
            empty("loss", self.loss.len()),
        ]
        .into_iter()
        .flatten()
        .next();
        if let Some(e) = first_empty {
            return Err(e);
        }
        for k in 0..self.controllers.len() {
            self.variant(k).map_err(|e| format!("--controllers: {e}"))?;
        }
        if !(1..=10_000).contains(&self.count) {
            return Err(format!("--count must be 1 to 10000, got {}", self.count));
        }
        if !(self.burst_ticks.is_finite() && self.burst_ticks >= 1.0) {
            return Err(format!(
                "--burst-ticks must be at least 1 (a burst lasts whole ticks), got {}",
                self.burst_ticks
            ));
        }
        let max = self.loss_model.max_rate(self.burst_ticks);
        if let Some(l) = self.loss.iter().find(|l| !(0.0..=max).contains(*l)) {
            return Err(format!(
                "--loss: {l} is not a loss rate the {} model can give with --burst-ticks {}: use 0 to {max:.4}",
                self.loss_model.name(),
                self.burst_ticks
            ));
        }
        if !(self.jitter_ms.is_finite() && self.jitter_ms >= 0.0) {
            return Err(format!(
                "--jitter-ms must be a number >= 0, got {}",
                self.jitter_ms
            ));
        }
        Ok(())
    }
}

/// Families by their names (`crowd-64`), as the command line spells them.
mod family_names {
    use crate::maps::families::Family;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[Family], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|f| f.name()))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Family>, D::Error> {
        Vec::<String>::deserialize(d)?
            .iter()
            .map(|n| {
                Family::from_name(n)
                    .ok_or_else(|| serde::de::Error::custom(format!("unknown family {n:?}")))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gemodel's chain has the asked long-run rate `p / (p + r)` and mean burst `1 / r`;
    /// the largest rate it can give has `p = 1`.
    #[test]
    fn gemodel_rate_and_burst() {
        for l in [0.1, 0.3, 0.5] {
            let (p, r) = gemodel(l, 5.0);
            assert!((p / (p + r) - l).abs() < 1e-12, "{l}");
            assert_eq!(r, 0.2);
        }
        let max = LossModel::Gemodel.max_rate(5.0);
        assert!((gemodel(max, 5.0).0 - 1.0).abs() < 1e-12);
        let mut ov = Overrides::default();
        LossModel::Gemodel.apply(0.0, 5.0, &mut ov);
        assert_eq!(ov, Overrides::default(), "loss 0 sets nothing");
        LossModel::Bernoulli.apply(0.3, 5.0, &mut ov);
        assert_eq!(ov.drop, Some(0.3));
    }
}
