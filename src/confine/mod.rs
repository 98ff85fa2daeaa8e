//! Keeping users' SUMO files inputs only.
//!
//! A client may send its own route file and network. SUMO treats parts of such files as
//! instructions to write: a vehicle carrying `<param key="has.ssm.device" value="true"/>` and
//! `<param key="device.ssm.file" value="/anywhere/x.xml"/>` makes SUMO write that file
//! wherever the process may write, including over the server's SQLite store. Two independent
//! defences, usable on their own, stop that:
//!
//! 1. [`check_routes`] and [`check_net`] accept a file only if every element, attribute and
//!    `<param>` key in it is on an allowlist of what a scenario needs, and no attribute value
//!    looks like a file path; they refuse DOCTYPE/ENTITY declarations, `<include>` and
//!    anything unknown, with an [`InputRejected`] that says where and why.
//! 2. [`restrict_writes_to`] (or [`WriteConfinement`]) uses Linux Landlock so that a process
//!    — typically a SUMO child, from a `pre_exec` hook — can afterwards create or change files
//!    only beneath its run directory, whatever its input asks for.
//!
//! The module depends on nothing else in the crate.
//!
//! ## `<param>` keys
//!
//! Keys starting with `has.` or `device.` are refused (they equip and configure SUMO devices,
//! and devices write output files). Any other key is accepted only if it is a plain
//! identifier (letters, digits, `_ - . :`, at most 100 characters), none of its words reads
//! like a file setting (`file`, `output`, `dir`, `path`, `prefix`, ...), and its value does
//! not look like a path. Such keys are either user data SUMO merely stores (and TraCI can
//! read) or model tuning (`junctionModel.*`, `carFollowModel.*`), none of which opens a file.
//! In a network, params are accepted on edges, lanes, junctions and connections only — not on
//! traffic lights, where an actuated program's `file` param names a detector output.

mod additional;
mod check;
mod config;
mod net;
mod routes;
mod sandbox;

pub use additional::{check_additional, redirect_outputs, OutputAttr};
pub use check::{FileKind, InputRejected};
pub use config::{check_scenario_path, check_sumocfg, parse_sumo_time, ScenarioConfig};
pub use sandbox::{
    landlock_abi, restrict_writes_to, ConfineError, LandlockAbsence, WriteConfinement,
};

/// Checks a user's SUMO route file (`.rou.xml`) against the allowlist.
///
/// Accepted: `<routes>` with `vType`, `vTypeDistribution`, `route`, `routeDistribution`,
/// `vehicle`, `flow`, `trip`, `interval`, `stop` (on a lane or edge) and `param`, with their
/// ordinary attributes (see the module docs for params). Refused: persons and containers,
/// `<include>`, stops at additional-file infrastructure (`busStop`, ...), device-equipping
/// attributes and params, any value that looks like a path, DOCTYPE/ENTITY declarations,
/// processing instructions, and anything unknown. The first offence is reported.
pub fn check_routes(xml: &str) -> Result<(), InputRejected> {
    routes::ROUTES.check(xml)
}

/// Checks a user's SUMO network (`.net.xml`) against the allowlist.
///
/// Accepted: what netconvert writes — `net`, `location`, `type`/`restriction`, `edge`,
/// `lane`, `neigh`, `stopOffset`, `tlLogic`/`phase`, `junction`/`request`, `connection`,
/// `prohibition`, `roundabout` and `param` (on edges, lanes, junctions, connections) with
/// their attributes. Refused: `<include>`, TAZ, programmable traffic-light logic,
/// traffic-light params, values that look like paths, DOCTYPE/ENTITY declarations, and
/// anything unknown. The first offence is reported.
pub fn check_net(xml: &str) -> Result<(), InputRejected> {
    net::NET.check(xml)
}

#[cfg(test)]
mod tests;
