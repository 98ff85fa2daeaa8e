//! The Rust side of `bridge/lcsim_bridge.py`: calls it through pyo3 and converts what it
//! returns into plain Rust structs ([`super::sim`]). The Python source is embedded at compile
//! time, so a worker needs only the venv's interpreter and libsumo, not the source tree.
//!
//! This module and [`super::python`] are the only ones that use pyo3.

use super::frames::SumoPose;
use super::sim::{
    JoinedEgo, SimStart, SimState, SumoCommand, SumoEgoLane, SumoRouteEdge, SumoRouteLane,
    SumoVehicle,
};
use super::{python, CosimError, FailureKind};
use crate::world::Collision;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule};
use std::ffi::CString;

/// The bridge module's source (`bridge/lcsim_bridge.py`).
pub const BRIDGE_SOURCE: &str = include_str!("../../bridge/lcsim_bridge.py");

type VehicleTuple = (String, f64, f64, f64, f64, i32, f64, f64);
type CollisionTuple = (String, String, String, f64, f64, f64);
/// Per lane: id, index, width, centre line, links to the next edge, off route, speed limit.
type RouteLaneTuple = (String, usize, f64, Vec<(f64, f64)>, Vec<usize>, bool, f64);
type RouteTuple = Vec<(String, Vec<RouteLaneTuple>)>;

fn convert_route(obj: &Bound<'_, PyAny>) -> PyResult<Vec<SumoRouteEdge>> {
    let route: RouteTuple = obj.get_item("route")?.extract()?;
    Ok(route_edges(route))
}

fn route_edges(route: RouteTuple) -> Vec<SumoRouteEdge> {
    route
        .into_iter()
        .map(|(id, lanes)| SumoRouteEdge {
            id,
            lanes: lanes
                .into_iter()
                .map(
                    |(id, index, width, shape, links, off_route, speed_limit)| SumoRouteLane {
                        id,
                        index,
                        width,
                        shape: shape.into_iter().map(|(x, y)| [x, y]).collect(),
                        links,
                        off_route,
                        speed_limit,
                    },
                )
                .collect(),
        })
        .collect()
}

/// libsumo, in this process. Only one may run a simulation at a time per process; the
/// worker owns exactly one.
pub struct Bridge {
    module: Py<PyModule>,
    started: bool,
}

fn py_error(kind: FailureKind, what: &str, err: PyErr) -> CosimError {
    CosimError::run(kind, format!("{what}: {err}"))
}

impl Bridge {
    /// Start the interpreter (once per process), import libsumo and load the bridge module.
    pub fn load() -> Result<Self, CosimError> {
        python::ensure_initialized()?;
        let code = CString::new(BRIDGE_SOURCE).map_err(|_| {
            CosimError::run(FailureKind::Python, "bridge source contains a NUL byte")
        })?;
        Python::attach(|py| {
            let module = PyModule::from_code(py, &code, c"lcsim_bridge.py", c"lcsim_bridge")
                .map_err(|e| py_error(FailureKind::Python, "loading the libsumo bridge", e))?;
            Ok(Bridge {
                module: module.unbind(),
                started: false,
            })
        })
    }

    /// SUMO's version string.
    pub fn version(&self) -> Result<String, CosimError> {
        Python::attach(|py| {
            self.module
                .bind(py)
                .getattr("version")
                .and_then(|f| f.call0())
                .and_then(|v| v.extract::<String>())
                .map_err(|e| py_error(FailureKind::Python, "reading SUMO's version", e))
        })
    }

    /// Median wall time (s) of `steps` bare `simulationStep()` calls timed inside Python:
    /// SUMO's own cost, the reference for the bridge's overhead.
    pub fn bare_step_timing(&mut self, steps: usize) -> Result<f64, CosimError> {
        Python::attach(|py| {
            self.module
                .bind(py)
                .getattr("bare_step_timing")
                .and_then(|f| f.call1((steps,)))
                .and_then(|v| v.extract::<f64>())
                .map_err(|e| py_error(FailureKind::Sumo, "timing bare steps", e))
        })
    }
}

fn convert_state(obj: &Bound<'_, PyAny>) -> PyResult<SimState> {
    let t: f64 = obj.get_item("time")?.extract()?;
    let vehicles: Vec<VehicleTuple> = obj.get_item("vehicles")?.extract()?;
    let ego: Option<(String, f64, f64, f64)> = obj.get_item("ego")?.extract()?;
    let fleet: Vec<(String, String, f64, f64, f64)> = obj.get_item("fleet")?.extract()?;
    let joined: Vec<(String, (String, String, String), RouteTuple)> =
        obj.get_item("joined")?.extract()?;
    let collisions: Vec<CollisionTuple> = obj.get_item("collisions")?.extract()?;
    // libsumo reports -1 for a vehicle that is on no lane (it has not been inserted yet).
    let lane = |index: i32| usize::try_from(index).unwrap_or(0);
    Ok(SimState {
        t,
        vehicles: vehicles
            .into_iter()
            .map(
                |(id, x, y, angle, speed, lane_index, length, width)| SumoVehicle {
                    id,
                    pose: SumoPose { x, y, angle },
                    speed,
                    lane_index: lane(lane_index),
                    length,
                    width,
                },
            )
            .collect(),
        ego: ego.map(
            |(lane_id, lane_width, lateral_offset, desired_speed)| SumoEgoLane {
                lane_id,
                lane_width,
                lateral_offset,
                desired_speed,
            },
        ),
        fleet: fleet
            .into_iter()
            .map(|(id, lane_id, lane_width, lateral_offset, desired_speed)| {
                (
                    id,
                    SumoEgoLane {
                        lane_id,
                        lane_width,
                        lateral_offset,
                        desired_speed,
                    },
                )
            })
            .collect(),
        joined: joined
            .into_iter()
            .map(|(id, (controller, rho_e, lane_rule), route)| {
                let given = |v: String| (!v.is_empty()).then_some(v);
                JoinedEgo {
                    id,
                    controller: given(controller),
                    rho_e: given(rho_e),
                    lane_rule: given(lane_rule),
                    route: route_edges(route),
                }
            })
            .collect(),
        collisions: collisions
            .into_iter()
            .map(
                |(collider, victim, kind, collider_speed, victim_speed, _lane_pos)| Collision {
                    t,
                    collider,
                    victim,
                    kind,
                    collider_speed,
                    victim_speed,
                },
            )
            .collect(),
    })
}

impl Bridge {
    /// Start the simulation and step it until the ego has departed (the warm-up, at most
    /// `start.max_warmup` s). Returns the state after the ego's insertion and the lanes of
    /// its route.
    /// Returns the state and the lanes of the ego's route.
    pub fn start(
        &mut self,
        start: &SimStart,
    ) -> Result<(SimState, Vec<SumoRouteEdge>), CosimError> {
        Python::attach(|py| {
            let config = PyDict::new(py);
            let set = |k: &str, v: Bound<'_, PyAny>| config.set_item(k, v);
            let conv = || -> PyResult<()> {
                set(
                    "sumocfg",
                    start
                        .sumocfg
                        .to_string_lossy()
                        .into_owned()
                        .into_pyobject(py)?
                        .into_any(),
                )?;
                set(
                    "ego_id",
                    start.ego_id.as_str().into_pyobject(py)?.into_any(),
                )?;
                config.set_item("ego_external", start.ego_external)?;
                config.set_item("hold_traffic_speed", start.hold_traffic_speed)?;
                config.set_item("traffic_lane_changes", start.traffic_lane_changes)?;
                config.set_item("max_warmup", start.max_warmup)?;
                config.set_item("fleet", start.fleet.clone())?;
                config.set_item("penetration", start.penetration)?;
                config.set_item("penetration_seed", start.penetration_seed)?;
                Ok(())
            };
            conv().map_err(|e| py_error(FailureKind::Python, "building the bridge config", e))?;
            // Even a failed start may leave libsumo half-open: close() must run after it.
            self.started = true;
            let ret = self
                .module
                .bind(py)
                .getattr("start")
                .and_then(|f| f.call1((config,)))
                .map_err(|e| py_error(FailureKind::Sumo, "starting SUMO", e))?;
            let state = convert_state(&ret)
                .map_err(|e| py_error(FailureKind::Python, "reading SUMO's state", e))?;
            let route = convert_route(&ret)
                .map_err(|e| py_error(FailureKind::Python, "reading the ego's route", e))?;
            Ok((state, route))
        })
    }

    /// Apply the ego command (None: leave the ego to SUMO) and the fleet's (one per fleet
    /// ego lcsim moves this step), and advance one step.
    pub fn step(
        &mut self,
        cmd: Option<SumoCommand>,
        fleet: &[(String, SumoCommand)],
    ) -> Result<SimState, CosimError> {
        let arg = cmd.map(|c| (c.pose.x, c.pose.y, c.pose.angle, c.speed));
        let fleet: Vec<(&str, f64, f64, f64, f64)> = fleet
            .iter()
            .map(|(id, c)| (id.as_str(), c.pose.x, c.pose.y, c.pose.angle, c.speed))
            .collect();
        Python::attach(|py| {
            let ret = self
                .module
                .bind(py)
                .getattr("step")
                .and_then(|f| f.call1((arg, fleet)))
                .map_err(|e| py_error(FailureKind::Sumo, "SUMO step", e))?;
            convert_state(&ret)
                .map_err(|e| py_error(FailureKind::Python, "reading SUMO's state", e))
        })
    }

    /// Close the simulation (SUMO writes its outputs). Idempotent.
    pub fn close(&mut self) {
        if !self.started {
            return;
        }
        self.started = false;
        Python::attach(|py| {
            // close() in the bridge swallows libsumo's own errors; nothing else can fail.
            let _ = self
                .module
                .bind(py)
                .getattr("close")
                .and_then(|f| f.call0());
        });
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        self.close();
    }
}
