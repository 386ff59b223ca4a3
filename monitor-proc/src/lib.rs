//! # monitor-proc — runs, scoring, reports, campaigns and benches
//!
//! Its rooms, each with one job:
//!
//! - [`run`]: one scenario in any mode — the `run` command;
//! - [`inprocess`]: plant, controller and FDI libraries stepped in one thread with the tick
//!   timing of docs/ARCHITECTURE.md — the deterministic reference for the multi-process run;
//! - [`pipeline`]: a multi-process run — [`pipeline::supervisor`] starts and watches the flight
//!   processes, [`pipeline::collector`] joins the four streams by tick and measures latency;
//! - [`score`]: per-tick scoring against the truth, and the one place report.json is built;
//! - [`report`]: the report.json structure;
//! - [`campaign`]: many scenarios, a summary, and the thesis matrix;
//! - [`artifacts`] and [`plots`]: timeseries.csv, report.html and summary.html (inline SVG);
//! - [`live`]: the dashboard or status line while a multi-process run flies;
//! - [`montecarlo`]: random flights drawn across every key's range, judged and tabled;
//! - [`bench`]: the bench commands (pipeline, scaling, transport, payload);
//! - [`foxglove`] and [`ground`]: run.mcap for Foxglove and PlotJuggler and the same channels
//!   served live to Foxglove, MAVLink for a ground station.

#![forbid(unsafe_code)]

pub mod artifacts;
pub mod bench;
pub mod campaign;
pub mod confusion;
pub mod crazypad;
pub mod flightlog;
pub mod foxglove;
pub mod ground;
pub mod identify;
pub mod inprocess;
pub mod live;
pub mod montecarlo;
pub mod pipeline;
pub mod plots;
pub mod replay;
pub mod report;
pub mod run;
pub mod score;
pub mod usdlog;
