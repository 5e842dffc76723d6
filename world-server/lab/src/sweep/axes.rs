//! The sweep's axes and their expansion: controllers, seeds, one axis per sweepable fault
//! (generated from the one fault declaration, `scenario/fault_fields.rs`) and sensing ranges.
//! Point `k` of a sweep is a mixed-radix number over the axes (the last axis fastest), so a
//! point's values depend only on its index: what makes `--shard` slices stable.

use crate::benchmark::Variant;
use rendezvous_engine::fault_field_list;
use rendezvous_engine::scenario::{Overrides, Scenario};
use rendezvous_engine::sim::faults::FaultSpec;
use serde::{Deserialize, Serialize};

/// When a swept column of `runs.csv`, or a plot against it, appears.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum When {
    Always,
    /// When more than one value is swept.
    Swept,
    Never,
}

impl When {
    fn holds(self, values: usize) -> bool {
        match self {
            When::Always => true,
            When::Swept => values > 1,
            When::Never => false,
        }
    }
}

/// One axis as a shard records it: its `runs.csv` column, its values as written (empty: the
/// scenario's value), and when its column and its plot appear.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisDef {
    pub column: String,
    pub values: Vec<String>,
    pub column_when: When,
    pub plot_when: When,
}

impl AxisDef {
    fn new<T: ToString>(column: &str, values: &[T], column_when: When, plot_when: When) -> Self {
        Self {
            column: column.to_string(),
            values: values.iter().map(T::to_string).collect(),
            column_when,
            plot_when,
        }
    }

    /// How many points the axis spans (an empty axis is the scenario's one value).
    pub fn points(&self) -> usize {
        self.values.len().max(1)
    }

    pub fn has_column(&self) -> bool {
        self.column_when.holds(self.values.len())
    }

    pub fn has_plot(&self) -> bool {
        self.plot_when.holds(self.values.len())
    }
}

/// Generates [`FaultAxes`] and [`fault_cells`] from the fault list, keeping the fields with a
/// sweep axis (`@keep` walks the list one field at a time).
macro_rules! fault_axes {
    ({} $($fields:tt)*) => {
        fault_axes!(@keep [] $($fields)*);
    };
    (@keep [$($kept:tt)*]
        #[doc = $doc:literal] $field:ident: $ty:ty
            => [sweep $col:ident $(| $alias:literal)?, column: $c:ident, plot: $p:ident];
            $($rest:tt)*) => {
        fault_axes!(@keep [$($kept)* [$doc, $field, $ty, $col, [$($alias)?], $c, $p]] $($rest)*);
    };
    (@keep [$($kept:tt)*]
        #[doc = $doc:literal] $field:ident: $ty:ty => [no sweep]; $($rest:tt)*) => {
        fault_axes!(@keep [$($kept)*] $($rest)*);
    };
    (@keep [$([$doc:literal, $field:ident, $ty:ty, $col:ident, [$($alias:literal)?], $c:ident, $p:ident])*]) => {
        /// `sweep`'s fault flags: a list of values per sweepable fault.
        #[derive(clap::Args, Debug, Clone, Default)]
        pub struct FaultAxes {
            $(
                #[doc = $doc]
                #[doc = ""]
                #[doc = "A sweep axis: comma-separated values, each run with every combination of the other axes."]
                #[arg(long, value_delimiter = ',' $(, visible_alias = $alias)?)]
                pub $col: Vec<$ty>,
            )*
        }

        impl FaultAxes {
            /// The fault axes in expansion order.
            pub fn defs(&self) -> Vec<AxisDef> {
                vec![$(AxisDef::new(stringify!($col), &self.$col, When::$c, When::$p),)*]
            }

            /// Sets the overrides of the values `digits` picks (one digit per axis, in order).
            fn apply(&self, digits: &[usize], ov: &mut Overrides) {
                let mut d = digits.iter();
                $(
                    if let Some(v) = d.next().and_then(|&k| self.$col.get(k)) {
                        ov.$field = Some(*v);
                    }
                )*
            }
        }

        /// The fault columns of one resolved run (robot 0's faults: a sweep sets all alike).
        fn fault_cells(f: &FaultSpec) -> Vec<(&'static str, String)> {
            vec![$((stringify!($col), f.$field.to_string()),)*]
        }
    };
}
fault_field_list!([fault_axes] {});

/// The swept values; an empty list keeps the scenario's value.
#[derive(Debug, Clone, Default)]
pub struct SweepSpec {
    pub controllers: Vec<Variant>,
    pub seeds: Vec<u64>,
    pub faults: FaultAxes,
    pub sensing_range: Vec<f64>,
    /// `run`'s overrides (duration, ...), applied to every run.
    pub base: Overrides,
}

impl SweepSpec {
    /// Every axis in expansion order: controllers outermost, sensing ranges innermost.
    pub fn axes(&self) -> Vec<AxisDef> {
        let mut v = vec![
            AxisDef::new(
                "controller",
                &labels(&self.controllers),
                When::Always,
                When::Never,
            ),
            AxisDef::new("seed", &self.seeds, When::Always, When::Never),
        ];
        v.extend(self.faults.defs());
        let range = AxisDef::new(
            "sensing_range",
            &self.sensing_range,
            When::Always,
            When::Swept,
        );
        v.push(range);
        v
    }

    /// How many points (runs) the sweep has, `None` past `usize`.
    pub fn point_count(&self) -> Option<usize> {
        point_count(&self.axes())
    }

    /// The overrides of point `k` (`k < point_count`), on top of the base overrides.
    pub fn overrides(&self, k: usize) -> Overrides {
        let digits = digits(&self.axes(), k);
        let mut ov = self.base.clone();
        if let Some(v) = self.controllers.get(digits[0]) {
            ov.controller = Some(v.kind);
            ov.circulation = Some(v.circulation);
        }
        if let Some(&s) = self.seeds.get(digits[1]) {
            ov.seed = Some(s);
        }
        self.faults.apply(&digits[2..], &mut ov);
        if let Some(&r) = digits.last().and_then(|&d| self.sensing_range.get(d)) {
            ov.sensing_range = Some(r);
        }
        ov
    }
}

/// What an axis's values count, read from its column's name (`_ticks`, `_ms`) or known
/// meaning: what its labels say after the name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Ticks,
    Ms,
    Metres,
    Probability,
    /// A correlation, a choice, a count: the name says it all.
    Plain,
}

impl Unit {
    pub fn of(column: &str) -> Self {
        match column {
            c if c.ends_with("_ticks") => Unit::Ticks,
            c if c.ends_with("_ms") => Unit::Ms,
            "noise" | "sensing_range" => Unit::Metres,
            c if c.ends_with("_correlation") => Unit::Plain,
            c if c == "drop"
                || c.ends_with("_loss")
                || c.ends_with("_miss")
                || c.contains("_ge_") =>
            {
                Unit::Probability
            }
            _ => Unit::Plain,
        }
    }
}

/// An axis's name with its unit, for a plot's axis or a table's header: a tick axis also
/// says how long a tick is (`dt`, when known), so delays read in seconds too.
pub fn axis_title(column: &str, dt: Option<f64>) -> String {
    match (Unit::of(column), dt) {
        (Unit::Ticks, Some(dt)) => format!("{column} (ticks; 1 tick = {} s)", seconds(dt)),
        (Unit::Ticks, None) => format!("{column} (ticks)"),
        (Unit::Ms, _) => format!("{column} (ms)"),
        (Unit::Metres, _) => format!("{column} (m)"),
        (Unit::Probability, _) => format!("{column} (probability)"),
        (Unit::Plain, _) => column.to_string(),
    }
}

/// One value of an axis with its unit: ticks as ticks and seconds (`20 (0.2 s)`), ms and
/// metres with theirs, anything else as written.
pub fn value_label(column: &str, value: &str, dt: Option<f64>) -> String {
    let number = value.parse::<f64>().ok();
    match (Unit::of(column), number, dt) {
        (Unit::Ticks, Some(v), Some(dt)) => format!("{value} ({} s)", seconds(v * dt)),
        (Unit::Ms, Some(_), _) => format!("{value} ms"),
        (Unit::Metres, Some(_), _) => format!("{value} m"),
        _ => value.to_string(),
    }
}

/// Seconds written without float noise (`7 * 0.01` is `0.07`).
fn seconds(s: f64) -> String {
    let t = format!("{s:.9}");
    let t = t.trim_end_matches('0').trim_end_matches('.');
    if t.is_empty() || t == "-0" {
        "0".into()
    } else {
        t.to_string()
    }
}

fn labels(vs: &[Variant]) -> Vec<String> {
    vs.iter().map(Variant::label).collect()
}

/// The number of points of these axes, `None` past `usize`.
pub fn point_count(axes: &[AxisDef]) -> Option<usize> {
    axes.iter()
        .try_fold(1usize, |n, a| n.checked_mul(a.points()))
}

/// Point `k`'s value index on every axis: `k` in the mixed radix of the axis lengths.
fn digits(axes: &[AxisDef], mut k: usize) -> Vec<usize> {
    let mut d = vec![0; axes.len()];
    for (slot, a) in d.iter_mut().zip(axes).rev() {
        *slot = k % a.points();
        k /= a.points();
    }
    d
}

/// Every swept column of a resolved run, as `runs.csv` writes it (the caller keeps those of
/// the columns the sweep shows).
pub fn swept_cells(sc: &Scenario) -> Vec<(&'static str, String)> {
    let variant = Variant {
        kind: sc.controller.kind,
        circulation: sc.controller.circulation,
    };
    let mut v = vec![
        ("controller", variant.label()),
        ("seed", sc.seed.to_string()),
    ];
    v.extend(fault_cells(&sc.faults.first().copied().unwrap_or_default()));
    v.push(("sensing_range", sc.robot.sensing_range.to_string()));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_expand_with_the_last_axis_fastest() {
        let spec = SweepSpec {
            seeds: vec![1, 2],
            faults: FaultAxes {
                noise: vec![0.0, 0.1, 0.2],
                ..FaultAxes::default()
            },
            ..SweepSpec::default()
        };
        assert_eq!(spec.point_count(), Some(6));
        let ov: Vec<Overrides> = (0..6).map(|k| spec.overrides(k)).collect();
        assert_eq!(ov[0].seed, Some(1));
        assert_eq!(ov[2].noise, Some(0.2));
        assert_eq!(ov[3].seed, Some(2));
        assert_eq!(ov[3].noise, Some(0.0));
        assert!(
            ov.iter()
                .all(|o| o.controller.is_none() && o.drop.is_none())
        );
    }

    /// Every axis names its unit; tick values say their seconds.
    #[test]
    fn axes_and_values_carry_their_units() {
        let dt = Some(0.01);
        assert_eq!(
            axis_title("sensing_delay_ticks", dt),
            "sensing_delay_ticks (ticks; 1 tick = 0.01 s)"
        );
        assert_eq!(
            axis_title("control_period_ticks", None),
            "control_period_ticks (ticks)"
        );
        assert_eq!(axis_title("extra_delay_ms", dt), "extra_delay_ms (ms)");
        assert_eq!(axis_title("noise", dt), "noise (m)");
        assert_eq!(axis_title("drop", dt), "drop (probability)");
        assert_eq!(axis_title("command_ge_p", dt), "command_ge_p (probability)");
        assert_eq!(axis_title("drop_correlation", dt), "drop_correlation");
        assert_eq!(value_label("sensing_delay_ticks", "7", dt), "7 (0.07 s)");
        assert_eq!(value_label("sensing_delay_ticks", "0", dt), "0 (0 s)");
        assert_eq!(value_label("sensing_delay_ticks", "100", dt), "100 (1 s)");
        assert_eq!(value_label("command_delay_ms", "50", dt), "50 ms");
        assert_eq!(value_label("sensing_range", "4", dt), "4 m");
        assert_eq!(value_label("reorder", "deliver", dt), "deliver");
    }

    #[test]
    fn every_sweepable_fault_is_an_axis_with_its_column() {
        let columns: Vec<String> = SweepSpec::default()
            .axes()
            .into_iter()
            .map(|a| a.column)
            .collect();
        assert_eq!(
            columns,
            [
                "controller",
                "seed",
                "sensing_delay_ticks",
                "sensing_delay_ms",
                "sensing_jitter_ticks",
                "sensing_jitter_ms",
                "sensing_delay_correlation",
                "sensing_delay_distribution",
                "command_delay_ticks",
                "command_delay_ms",
                "command_jitter_ticks",
                "command_jitter_ms",
                "command_delay_correlation",
                "command_delay_distribution",
                "reorder",
                "extra_delay_ms",
                "drop",
                "drop_correlation",
                "command_ge_p",
                "command_ge_r",
                "command_ge_loss_bad",
                "command_ge_loss_good",
                "sensing_loss",
                "sensing_loss_correlation",
                "sensing_ge_p",
                "sensing_ge_r",
                "sensing_ge_loss_bad",
                "sensing_ge_loss_good",
                "on_command_loss",
                "command_timeout_ms",
                "noise",
                "neighbour_miss",
                "obstacle_miss",
                "control_period_ticks",
                "sensing_range",
            ]
        );
        let shown: Vec<String> = SweepSpec::default()
            .axes()
            .into_iter()
            .filter(AxisDef::has_column)
            .map(|a| a.column)
            .collect();
        assert_eq!(
            shown,
            [
                "controller",
                "seed",
                "sensing_delay_ticks",
                "drop",
                "noise",
                "sensing_range"
            ]
        );
    }
}
