//! lcsim: safe and personalised autonomous lane changes, co-simulated with SUMO.
//!
//! The crate is layered (see ARCHITECTURE.md); each module uses only those listed before it:
//! - [`params`] (every model parameter), [`geometry`] (vehicles as rectangles), [`road`]
//!   (the road's own frame along a route), [`confine`] (users' SUMO files accepted only as
//!   inputs; OS write confinement);
//! - [`decision`] (paper Section III) and [`motion`] (Section IV): pure numerical cores;
//! - [`pilot`]: the two cores together, one call per control period;
//! - [`record`]: the trace, its summary, `result.json`;
//! - [`world`]: the `World` trait, the drivers, the one simulation loop, the constant-speed world;
//! - `sumo` (feature `sumo`): SUMO as a world, through libsumo in worker processes;
//! - [`run`]: the run request shared by the CLI and the API, and its execution;
//!   `cluster` (feature `sumo`): the Ray driver, for work sent to a Ray cluster;
//! - [`engine`]: runs executed, one or many, on this machine or a Ray cluster (seed
//!   matrices, sweeps, what a cluster node runs);
//! - `server`: the REST/JSON API over SQLite, and the web page;
//! - [`plot`]: the paper's figures of a `result.json` as SVG files (`lcsim plot`).
#![warn(missing_docs)]

#[cfg(feature = "sumo")]
pub mod cluster;
pub mod confine;
pub mod decision;
pub mod engine;
pub mod geometry;
pub mod motion;
pub mod params;
pub mod pilot;
pub mod plot;
pub mod record;
pub mod road;
pub mod run;
pub mod server;
#[cfg(feature = "sumo")]
pub mod sumo;
pub mod world;
