//! Flights: every test here flies in-process (or through the four processes in lockstep, which
//! keeps no clock), so its outcome is deterministic and it may share the machine's two cores
//! with the others. One test binary for all of them: each binary links the whole workspace with
//! thin LTO, and one per file cost CI more time than the tests themselves (README "Tests").

mod any_moment;
mod beyond;
mod controller;
mod crazypad;
mod effects;
mod properties;
mod random_flights;
mod rejoin;
mod reports;
mod thesis;
