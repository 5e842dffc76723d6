//! The fault fields, declared once, in [`fault_field_list!`]. `[faults]`, every
//! `[[faults.robot]]` entry, the command line (`run`'s flags, through [`super::Overrides`]),
//! [`RawFaultFields`] and `sweep`'s axes (`lab/sweep_axes.rs`) are all generated from that
//! list, so a new fault is one line there (and its check in `validate.rs`, its effect in
//! `sim/faults.rs`).

/// The one declaration of the fault fields. Each line: its doc (one line, also `run --help`),
/// its name (scenario key, `run` flag, [`super::FaultSpec`] field), its type, and
/// its sweep axis: `sweep COLUMN, column: WHEN, plot: WHEN` or `sweep COLUMN | "ALIAS", ...`
/// (the sweep flag is `--COLUMN` with `-` for `_`, `--ALIAS` an old name kept; COLUMN names the `runs.csv` column and the plots (`strict-success-vs-COLUMN.svg`, ...);
/// WHEN is `Always` or `Swept`, i.e. when more than one value is swept) or `no sweep`.
///
/// Called with a macro path and a context token tree, it calls that macro with the context
/// followed by the list (the callback pattern: one list, many generated items).
#[macro_export]
#[doc(hidden)]
macro_rules! fault_field_list {
    ([$($then:tt)*] $ctx:tt) => {
        $($then)*! {
            $ctx
            #[doc = "Fault: every robot acts on sensing this many ticks old (the mean delay when jittered)."]
            sensing_delay_ticks: u32 => [sweep sensing_delay_ticks | "delay-ticks", column: Always, plot: Always];
            #[doc = "Fault: the sensing delay in simulated ms instead of ticks (a whole number of ticks of dt)."]
            sensing_delay_ms: f64 => [sweep sensing_delay_ms, column: Swept, plot: Swept];
            #[doc = "Fault: jitter of the sensing delay in ticks (netem's delay JITTER)."]
            sensing_jitter_ticks: f64 => [sweep sensing_jitter_ticks, column: Swept, plot: Swept];
            #[doc = "Fault: the sensing jitter in simulated ms instead of ticks."]
            sensing_jitter_ms: f64 => [sweep sensing_jitter_ms, column: Swept, plot: Swept];
            #[doc = "Fault: correlation of consecutive sensing delays, 0 to 1 (exclusive)."]
            sensing_delay_correlation: f64 => [sweep sensing_delay_correlation, column: Swept, plot: Swept];
            #[doc = "Fault: distribution of the sensing delay: uniform, normal or pareto."]
            sensing_delay_distribution: $crate::scenario::DelayDistribution => [sweep sensing_delay_distribution, column: Swept, plot: Never];
            #[doc = "Fault: every command is applied this many ticks late (the mean delay when jittered)."]
            command_delay_ticks: u32 => [sweep command_delay_ticks, column: Swept, plot: Swept];
            #[doc = "Fault: the command delay in simulated ms instead of ticks (a whole number of ticks of dt)."]
            command_delay_ms: f64 => [sweep command_delay_ms, column: Swept, plot: Swept];
            #[doc = "Fault: jitter of the command delay in ticks."]
            command_jitter_ticks: f64 => [sweep command_jitter_ticks, column: Swept, plot: Swept];
            #[doc = "Fault: the command jitter in simulated ms instead of ticks."]
            command_jitter_ms: f64 => [sweep command_jitter_ms, column: Swept, plot: Swept];
            #[doc = "Fault: correlation of consecutive command delays, 0 to 1 (exclusive)."]
            command_delay_correlation: f64 => [sweep command_delay_correlation, column: Swept, plot: Swept];
            #[doc = "Fault: distribution of the command delay: uniform, normal or pareto."]
            command_delay_distribution: $crate::scenario::DelayDistribution => [sweep command_delay_distribution, column: Swept, plot: Never];
            #[doc = "Fault: what a message overtaken by a newer one does: drop-stale or deliver."]
            reorder: $crate::scenario::Reorder => [sweep reorder, column: Swept, plot: Never];
            #[doc = "Fault (realtime): extra wall-clock delay before a command may be applied, in ms."]
            // Realtime only: a sweep refuses it unless `--mode realtime` (lockstep ignores it).
            extra_delay_ms: f64 => [sweep extra_delay_ms, column: Swept, plot: Swept];
            #[doc = "Fault: probability that a command is dropped."]
            drop: f64 => [sweep drop, column: Always, plot: Swept];
            #[doc = "Fault: correlation of consecutive command drops, 0 to 1 (exclusive)."]
            drop_correlation: f64 => [sweep drop_correlation, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott command loss, good to bad per tick (netem gemodel p)."]
            command_ge_p: f64 => [sweep command_ge_p, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott command loss, bad to good per tick (netem gemodel r)."]
            command_ge_r: f64 => [sweep command_ge_r, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott command loss probability in the bad state (netem 1-h; default 1)."]
            command_ge_loss_bad: f64 => [sweep command_ge_loss_bad, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott command loss probability in the good state (netem 1-k; default 0)."]
            command_ge_loss_good: f64 => [sweep command_ge_loss_good, column: Swept, plot: Swept];
            #[doc = "Fault: probability that a sensing message is lost (the robot keeps the last one)."]
            sensing_loss: f64 => [sweep sensing_loss, column: Swept, plot: Swept];
            #[doc = "Fault: correlation of consecutive sensing losses, 0 to 1 (exclusive)."]
            sensing_loss_correlation: f64 => [sweep sensing_loss_correlation, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott sensing loss, good to bad per tick (netem gemodel p)."]
            sensing_ge_p: f64 => [sweep sensing_ge_p, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott sensing loss, bad to good per tick (netem gemodel r)."]
            sensing_ge_r: f64 => [sweep sensing_ge_r, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott sensing loss probability in the bad state (netem 1-h; default 1)."]
            sensing_ge_loss_bad: f64 => [sweep sensing_ge_loss_bad, column: Swept, plot: Swept];
            #[doc = "Fault: Gilbert-Elliott sensing loss probability in the good state (netem 1-k; default 0)."]
            sensing_ge_loss_good: f64 => [sweep sensing_ge_loss_good, column: Swept, plot: Swept];
            #[doc = "Fault: what a robot does on a tick without a fresh command: stop or hold-last."]
            on_command_loss: $crate::scenario::OnCommandLoss => [sweep on_command_loss, column: Swept, plot: Never];
            #[doc = "Fault: hold-last watchdog: simulated ms without a fresh command before a holding robot stops (default 200)."]
            command_timeout_ms: f64 => [sweep command_timeout_ms, column: Swept, plot: Swept];
            #[doc = "Fault: standard deviation of Gaussian noise on sensed positions."]
            noise: f64 => [sweep noise, column: Always, plot: Swept];
            #[doc = "Fault: probability that each sensed neighbour is missing from a tick's sensing."]
            neighbour_miss: f64 => [sweep neighbour_miss, column: Swept, plot: Swept];
            #[doc = "Fault: probability that the obstacle point is missing from a tick's sensing."]
            obstacle_miss: f64 => [sweep obstacle_miss, column: Swept, plot: Swept];
            #[doc = "Fault: the robot decides every this many ticks; the world re-applies its last decision between (default 1)."]
            control_period_ticks: u32 => [sweep control_period_ticks, column: Swept, plot: Swept];
        }
    };
}

/// Generates [`RawFaultFields`] from the list.
macro_rules! raw_fault_fields {
    ({} $(#[doc = $doc:literal] $field:ident: $ty:ty => [$($axis:tt)*];)*) => {
        /// The fault values of any one source, before validation.
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct RawFaultFields {
            $(#[doc = $doc] pub $field: Option<$ty>,)*
            /// Scenario tables only: the command line's `--sensing-range` is not a fault.
            pub sensing_range: Option<f64>,
        }
    };
}
fault_field_list!([raw_fault_fields] {});

impl RawFaultFields {
    /// These values with a scenario table's `sensing_range`.
    pub fn with_range(self, sensing_range: Option<f64>) -> Self {
        Self {
            sensing_range,
            ..self
        }
    }
}

/// Declares `struct` with its own fields followed by every fault field of the list, and
/// `fault_fields()` to read them. A trailing `#[arg(long)]` gives each fault field that
/// attribute (the command line's structs); without it they have none (the scenario tables).
macro_rules! with_fault_fields {
    ($($decl:tt)*) => {
        $crate::fault_field_list!(
            [$crate::scenario::fault_fields::with_fault_fields_impl] { $($decl)* }
        );
    };
}
pub(crate) use with_fault_fields;

/// [`with_fault_fields!`] called back with the list.
macro_rules! with_fault_fields_impl {
    (
        { $(#[$meta:meta])* pub struct $name:ident { $($own:tt)* } #[arg(long)] }
        $(#[doc = $doc:literal] $field:ident: $ty:ty => [$($axis:tt)*];)*
    ) => {
        $(#[$meta])*
        pub struct $name {
            $($own)*
            $(#[doc = $doc] #[arg(long)] pub $field: Option<$ty>,)*
        }
        $crate::scenario::fault_fields::with_fault_fields_impl!(@read $name $($field)*);
    };
    (
        { $(#[$meta:meta])* pub struct $name:ident { $($own:tt)* } }
        $(#[doc = $doc:literal] $field:ident: $ty:ty => [$($axis:tt)*];)*
    ) => {
        $(#[$meta])*
        pub struct $name {
            $($own)*
            $(#[doc = $doc] pub $field: Option<$ty>,)*
        }
        $crate::scenario::fault_fields::with_fault_fields_impl!(@read $name $($field)*);
    };
    (@read $name:ident $($field:ident)*) => {
        impl $name {
            /// The fault values this source sets (`sensing_range` is the caller's).
            pub fn fault_fields(&self) -> $crate::scenario::fault_fields::RawFaultFields {
                $crate::scenario::fault_fields::RawFaultFields {
                    $($field: self.$field,)*
                    sensing_range: None,
                }
            }
        }
    };
}
pub(crate) use with_fault_fields_impl;
