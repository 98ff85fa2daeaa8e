//! lcsim: safe and personalised autonomous lane changes, co-simulated with SUMO.
//!
//! The crate is layered (see ARCHITECTURE.md): [`params`] holds every model parameter;
//! [`decision`] (paper Section III) and [`motion`] (Section IV) are pure numerical cores with
//! plain data in and out; `cosim` couples them to SUMO; `server` exposes runs over HTTP.

pub mod confine;
pub mod cosim;
pub mod decision;
pub mod motion;
pub mod params;
pub mod pilot;
pub mod run;
pub mod runner;
pub mod server;
