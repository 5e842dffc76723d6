//! The fault fields, declared once, in [`fault_field_list!`]. `[faults]`, every
//! `[[faults.robot]]` entry, the command line (`run`'s flags, through [`super::Overrides`]),
//! [`RawFaultFields`] and `sweep`'s axes (`lab/sweep_axes.rs`) are all generated from that
//! list, so a new fault is one line there (and its check in `validate.rs`, its effect in
//! `sim/faults.rs`).

/// The one declaration of the fault fields. Each line: its doc (one line, also `run --help`),
/// its name (scenario key, `run` flag, [`super::FaultSpec`] field), its type, and
/// its sweep axis: `sweep COLUMN, column: WHEN, plot: WHEN` (the sweep flag is `--COLUMN`
/// with `-` for `_`, COLUMN names the `runs.csv` column and the plot `all-in-vs-COLUMN.svg`;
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
            #[doc = "Fault: every robot acts on sensing this many ticks old."]
            sensing_delay_ticks: u32 => [sweep delay_ticks, column: Always, plot: Always];
            #[doc = "Fault: every command is applied this many ticks late."]
            command_delay_ticks: u32 => [sweep command_delay_ticks, column: Swept, plot: Swept];
            #[doc = "Fault (realtime): extra wall-clock delay before a command may be applied, in ms."]
            // Realtime only: sweeps run lockstep, where it changes nothing.
            extra_delay_ms: f64 => [no sweep];
            #[doc = "Fault: probability that a command is dropped."]
            drop: f64 => [sweep drop, column: Always, plot: Swept];
            #[doc = "Fault: standard deviation of Gaussian noise on sensed positions."]
            noise: f64 => [sweep noise, column: Always, plot: Swept];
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
