//! Plots the lab's experiments share, so the study and the sweep draw the same way.
//! [`heatmap`]: a grid of cells coloured by a value with the value written in each, for two
//! swept axes at once (the robustness study's delay x loss; a sweep's two axes, one map per
//! controller), so no axis is averaged away out of sight. [`lines`]: shares against one
//! axis, one line per controller.

pub mod heatmap;
pub mod lines;

/// `name` fit for a file name (`:` is not welcome in every file system).
pub fn file_safe(name: &str) -> String {
    name.replace([':', '/', ' '], "-")
}
