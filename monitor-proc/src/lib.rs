//! # monitor-proc — scoring, reports, runs and campaigns
//!
//! - [`score`]: per-tick scoring against the truth (DESIGN.md §6 definitions);
//! - [`report`]: the report.json structure;
//! - [`inprocess`]: plant, controller and FDI libraries stepped in one thread with the tick
//!   timing of DESIGN.md §3 (Command_k answers Sensor_k using Health_{k−1}; Health_k uses the
//!   command applied over [t_{k−1}, t_k]) — the deterministic reference for the multi-process run;
//! - [`campaign`]: many scenarios, a summary;
//! - [`artifacts`] and [`plots`]: timeseries.csv, report.html and summary.html (inline SVG).

#![forbid(unsafe_code)]

pub mod artifacts;
pub mod campaign;
pub mod inprocess;
pub mod plots;
pub mod report;
pub mod score;
