//! Plots the lab's experiments share. [`heatmap`]: a grid of cells coloured by a value with
//! the value written in each, for two swept axes at once (the robustness study's delay x
//! loss; a sweep's controller x axis), so no axis is averaged away out of sight.

pub mod heatmap;
