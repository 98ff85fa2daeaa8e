//! Who drives the ego: the paper's pilot, SUMO's own model, or an open-loop reference
//! (lane keeping, a scripted lane change). A [`Snapshot`] in, a [`DriverStep`] out, one call
//! per step; the same drivers run in every world.

use super::{EgoCommand, FleetMarks, Snapshot};
use crate::decision::InputError;
use crate::geometry::Vehicle;
use crate::motion::{model, ControllerKind, EgoState, Input};
use crate::params::Params;
use crate::pilot::{LaneAvailability, LaneRule, Observation, Pilot, PilotStep};
use crate::road::{RoadLayout, RoadPose};
use serde::{Deserialize, Serialize};

/// What a driver did at one step.
#[derive(Debug, Clone)]
pub struct DriverStep {
    /// The command for the next step.
    pub command: EgoCommand,
    /// The ego's model state the driver planned from and the inputs it applies, for
    /// drivers that own the ego's dynamics (the pilot); others leave the state to the world.
    pub model: Option<(EgoState, Input)>,
    /// The pilot's decision and control record.
    pub pilot: Option<PilotStep>,
}

impl DriverStep {
    fn command(command: EgoCommand) -> Self {
        DriverStep {
            command,
            model: None,
            pilot: None,
        }
    }
}

/// Why a driver could not give a command: the run ends `failed` with this as its reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    /// The decision core refused what the pilot handed it (a quantity that is not finite
    /// or out of its range).
    #[error(transparent)]
    Decision(#[from] InputError),
    /// Integrating the ego's model gave a state that is not finite.
    #[error("the ego's model state became non-finite: {0}")]
    NonFiniteState(String),
    /// The command is not a pose a world can take (not finite, or a negative speed).
    #[error("it commanded an invalid pose (x {x}, y {y}, psi {psi}, speed {speed})")]
    InvalidCommand {
        /// m
        x: f64,
        /// m
        y: f64,
        /// rad
        psi: f64,
        /// m/s
        speed: f64,
    },
}

/// An ego driver. Called once per step with the world's state and the step length. `Send`:
/// the fleet's drivers of one step run on several threads.
pub trait EgoDriver: Send {
    /// The command for the next step; an error ends the run with the driver's reason.
    fn step(&mut self, snapshot: &Snapshot, dt: f64) -> Result<DriverStep, DriverError>;
}

/// The drivers a run can use, by name (serialisable: a SUMO run builds its driver in the
/// worker process).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum DriverSpec {
    /// SUMO drives the ego (Krauss car-following, LC2013 lane changing): the reference a
    /// SUMO user would pick. Only the SUMO world can.
    Sumo,
    /// SUMO drives the ego with its sublane model on (`--lateral-resolution`, from
    /// `cosim.sublane_resolution`): lane changes by SL2015, the default model of a sublane
    /// simulation, with a lateral speed instead of a jump. SUMO's lateral resolution is
    /// global, so every vehicle of such a run is simulated on sublanes (and changes lanes
    /// by SL2015 where it may change lanes at all). Only the SUMO world can.
    SumoSublane,
    /// Constant speed along the ego's initial lane; `speed` None keeps the initial speed.
    LaneKeeping {
        /// m/s
        speed: Option<f64>,
    },
    /// Lane keeping at constant speed, then from `start_time` a move of `lateral_offset`
    /// metres (positive = left) over `duration` seconds with a smooth (cosine) profile.
    ScriptedLaneChange {
        /// s after the start
        start_time: f64,
        /// s
        duration: f64,
        /// m
        lateral_offset: f64,
    },
    /// The paper's decision making and motion controller (`cdt-apf-mpc` or the `apf-mpc`
    /// baseline); `fixed_rho` replaces the fuzzy estimate of rho_e.
    Pilot {
        /// Which controller.
        controller: ControllerKind,
        /// rho_e in [0, 1], or None for the estimate.
        fixed_rho: Option<f64>,
        /// Which adjacent lanes the ego may change into (Remark 5.1), default keep-right.
        #[serde(default)]
        lane_rule: LaneRule,
    },
}

impl DriverSpec {
    /// The reason this spec cannot drive, if any.
    pub fn check(&self) -> Result<(), String> {
        let bad = |m: &str| Err(m.to_string());
        match self {
            DriverSpec::Sumo | DriverSpec::SumoSublane => Ok(()),
            DriverSpec::Pilot { fixed_rho, .. } => match fixed_rho {
                Some(r) if !(0.0..=1.0).contains(r) => bad("fixed rho_e must lie in [0, 1]"),
                _ => Ok(()),
            },
            DriverSpec::LaneKeeping { speed } => match speed {
                Some(v) if !(v.is_finite() && (0.0..=100.0).contains(v)) => {
                    bad("lane keeping speed must lie in [0, 100] m/s")
                }
                _ => Ok(()),
            },
            DriverSpec::ScriptedLaneChange {
                start_time,
                duration,
                lateral_offset,
            } => {
                if !(start_time.is_finite() && *start_time >= 0.0) {
                    bad("scripted lane change start_time must be >= 0")
                } else if !(duration.is_finite() && *duration > 0.0) {
                    bad("scripted lane change duration must be > 0")
                } else if !(lateral_offset.is_finite() && lateral_offset.abs() <= 20.0) {
                    bad("scripted lane change lateral_offset must be within +-20 m")
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Who drives, as records name it: the controller's name, `sumo`, `sumo-sl2015`,
    /// `lane-keeping` or `scripted-lane-change`.
    pub fn name(&self) -> String {
        match self {
            DriverSpec::Sumo => "sumo".into(),
            DriverSpec::SumoSublane => "sumo-sl2015".into(),
            DriverSpec::LaneKeeping { .. } => "lane-keeping".into(),
            DriverSpec::ScriptedLaneChange { .. } => "scripted-lane-change".into(),
            DriverSpec::Pilot { controller, .. } => controller.name().into(),
        }
    }

    /// The driver spec of a fleet ego: this spec's, with what the ego's own files say
    /// (`marks`) overriding it and, for its aggressiveness, then the fleet's draw
    /// (`drawn_rho`: `Some(None)` for its own estimate, `Some(Some(r))` for a fixed rho_e;
    /// None: this spec's). A mark naming a controller makes the ego the pilot's even when
    /// this spec is SUMO's own model.
    pub fn for_fleet(&self, marks: &FleetMarks, drawn_rho: Option<Option<f64>>) -> DriverSpec {
        let rho = |own: Option<f64>| marks.rho_e.or(drawn_rho).unwrap_or(own);
        match (marks.controller, self) {
            (
                controller,
                DriverSpec::Pilot {
                    controller: own,
                    fixed_rho,
                    lane_rule,
                },
            ) => DriverSpec::Pilot {
                controller: controller.unwrap_or(*own),
                fixed_rho: rho(*fixed_rho),
                lane_rule: marks.lane_rule.unwrap_or(*lane_rule),
            },
            (Some(controller), _) => DriverSpec::Pilot {
                controller,
                fixed_rho: rho(None),
                lane_rule: marks.lane_rule.unwrap_or_default(),
            },
            (None, spec) => spec.clone(),
        }
    }

    /// rho_e fixed by this spec, if any.
    pub fn fixed_rho(&self) -> Option<f64> {
        match self {
            DriverSpec::Pilot { fixed_rho, .. } => *fixed_rho,
            _ => None,
        }
    }

    /// The lane rule this spec drives by (the pilot's only).
    pub fn lane_rule(&self) -> Option<LaneRule> {
        match self {
            DriverSpec::Pilot { lane_rule, .. } => Some(*lane_rule),
            _ => None,
        }
    }

    /// Build the driver this spec names.
    pub fn build(&self, params: &Params) -> Box<dyn EgoDriver> {
        match self {
            DriverSpec::Sumo | DriverSpec::SumoSublane => Box::new(WorldDriven),
            DriverSpec::Pilot {
                controller,
                fixed_rho,
                lane_rule,
            } => Box::new(PilotDriver::new(
                params.clone(),
                *controller,
                *fixed_rho,
                *lane_rule,
            )),
            DriverSpec::LaneKeeping { speed } => Box::new(LaneKeeping::new(*speed)),
            DriverSpec::ScriptedLaneChange {
                start_time,
                duration,
                lateral_offset,
            } => Box::new(ScriptedLaneChange {
                keep: LaneKeeping::new(None),
                start_time: *start_time,
                duration: *duration,
                lateral_offset: *lateral_offset,
            }),
        }
    }
}

/// The world drives the ego.
struct WorldDriven;

impl EgoDriver for WorldDriven {
    fn step(&mut self, _: &Snapshot, _: f64) -> Result<DriverStep, DriverError> {
        Ok(DriverStep::command(EgoCommand::WorldDrives))
    }
}

/// The paper's pilot. It owns the ego's dynamic state (the 3-DOF model's x, y, psi, v_x,
/// v_y, r): at each step it plans from that state, integrates the model over one step and
/// commands the world to place the ego where the model says it is next. The world's
/// report of the ego is not fed back (SUMO has no lateral dynamics to add); the loop checks
/// every step that the world put the ego where it was told (the sync error).
struct PilotDriver {
    pilot: Pilot,
    params: Params,
    /// The ego's model state, network coordinates.
    state: Option<EgoState>,
    /// The other vehicles in the road frame (reused buffer).
    others: Vec<Vehicle>,
}

impl PilotDriver {
    fn new(
        params: Params,
        controller: ControllerKind,
        fixed_rho: Option<f64>,
        lane_rule: LaneRule,
    ) -> Self {
        PilotDriver {
            pilot: Pilot::new(params.clone(), controller, fixed_rho, lane_rule),
            params,
            state: None,
            others: Vec::new(),
        }
    }
}

impl EgoDriver for PilotDriver {
    fn step(&mut self, snapshot: &Snapshot, dt: f64) -> Result<DriverStep, DriverError> {
        let layout = snapshot.road.as_ref();
        let e = &snapshot.ego;
        // The plant: the 3-DOF model in network coordinates (exact, no frame involved).
        let plant = *self.state.get_or_insert(EgoState {
            x: e.x,
            y: e.y,
            psi: e.psi,
            vx: e.speed,
            vy: 0.0,
            r: 0.0,
        });
        // The cores see the road unrolled: the ego and every other vehicle in (s, d).
        let pose = layout.to_road(plant.x, plant.y, plant.psi);
        let road = layout.road_at(pose.s);
        let ego = EgoState {
            x: pose.s,
            y: pose.d,
            psi: pose.psi,
            ..plant
        };
        self.others.clear();
        self.others.extend(snapshot.others.iter().map(|o| {
            let p = layout.to_road_seen_from(o.x, o.y, o.psi, pose.s);
            // The pilot reads each one's lane off d itself (numbered as at the ego); `lane`
            // stays SUMO's.
            Vehicle {
                x: p.s,
                y: p.d,
                psi: p.psi,
                ..o.clone()
            }
        }));
        let lanes =
            LaneAvailability::at(layout, &self.params, pose.s, road.lane_of(pose.d), e.speed);
        let step = self.pilot.step(&Observation {
            t: snapshot.t,
            ego,
            road,
            lanes,
            others: &self.others,
            desired_speed: snapshot.ego_desired_speed,
        })?;
        let input = step.control.input;
        let next = EgoState::from_array(&model::step(
            &self.params.vehicle,
            &plant.to_array(),
            &input.to_array(),
            dt,
            0.0,
        ));
        if !next.is_finite() {
            return Err(DriverError::NonFiniteState(format!("{next:?}")));
        }
        self.state = Some(next);
        Ok(DriverStep {
            command: EgoCommand::Pose {
                x: next.x,
                y: next.y,
                psi: next.psi,
                speed: next.vx.max(0.0),
            },
            model: Some((plant, input)),
            pilot: Some(step),
        })
    }
}

/// Kinematic lane keeping: constant speed along the road from the ego's initial pose, at a
/// constant offset in the road's frame (so it follows a bend). Its own state is the
/// reference, so the world's reports never feed back into the command.
struct LaneKeeping {
    speed: Option<f64>,
    state: Option<Reference>,
}

#[derive(Debug, Clone, Copy)]
struct Reference {
    /// Road-frame position of the ego's centre (m).
    s: f64,
    d: f64,
    speed: f64,
    t0: f64,
}

impl LaneKeeping {
    fn new(speed: Option<f64>) -> Self {
        LaneKeeping { speed, state: None }
    }

    /// Advance one step; the reference after it and the time since the start.
    fn advance(&mut self, snapshot: &Snapshot, dt: f64) -> (Reference, f64) {
        let speed = self.speed;
        let st = self.state.get_or_insert_with(|| {
            let p = snapshot
                .road
                .to_road(snapshot.ego.x, snapshot.ego.y, snapshot.ego.psi);
            Reference {
                s: p.s,
                d: p.d,
                speed: speed.unwrap_or(snapshot.ego.speed),
                t0: snapshot.t,
            }
        });
        st.s += st.speed * dt;
        (*st, snapshot.t + dt - st.t0)
    }
}

/// The network pose of road-frame (s, d) with heading `psi` relative to the road.
fn pose_on(road: &RoadLayout, s: f64, d: f64, psi: f64, speed: f64) -> EgoCommand {
    let (x, y, psi) = road.to_network(&RoadPose { s, d, psi });
    EgoCommand::Pose { x, y, psi, speed }
}

impl EgoDriver for LaneKeeping {
    fn step(&mut self, snapshot: &Snapshot, dt: f64) -> Result<DriverStep, DriverError> {
        let (st, _) = self.advance(snapshot, dt);
        Ok(DriverStep::command(pose_on(
            &snapshot.road,
            st.s,
            st.d,
            0.0,
            st.speed,
        )))
    }
}

/// A scripted lane change for tests and demonstrations (not a controller: open loop).
struct ScriptedLaneChange {
    keep: LaneKeeping,
    start_time: f64,
    duration: f64,
    lateral_offset: f64,
}

impl EgoDriver for ScriptedLaneChange {
    fn step(&mut self, snapshot: &Snapshot, dt: f64) -> Result<DriverStep, DriverError> {
        use std::f64::consts::PI;
        let (st, elapsed) = self.keep.advance(snapshot, dt);
        // Lateral offset d(u) = D (1 - cos(pi u)) / 2 for u in [0, 1]; its slope gives the yaw.
        let u = ((elapsed - self.start_time) / self.duration).clamp(0.0, 1.0);
        let d = self.lateral_offset * 0.5 * (1.0 - (PI * u).cos());
        let dd_ds = if u > 0.0 && u < 1.0 && st.speed > 0.0 {
            self.lateral_offset * 0.5 * PI * (PI * u).sin() / (self.duration * st.speed)
        } else {
            0.0
        };
        Ok(DriverStep::command(pose_on(
            &snapshot.road,
            st.s,
            st.d + d,
            dd_ds.atan(),
            st.speed,
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vehicle;

    fn snapshot(t: f64, x: f64, y: f64, speed: f64) -> Snapshot {
        Snapshot {
            t,
            ego: Vehicle {
                id: "ego".into(),
                x,
                y,
                psi: 0.0,
                speed,
                lane: 0,
                length: 4.5,
                width: 1.8,
            },
            others: vec![],
            ego_desired_speed: None,
            road: std::sync::Arc::new(RoadLayout::straight(3.5, 2, -100.0, 2000.0)),
            sumo_lane: None,
            collisions: vec![],
        }
    }

    fn pose(step: DriverStep) -> (f64, f64, f64, f64) {
        match step.command {
            EgoCommand::Pose { x, y, psi, speed } => (x, y, psi, speed),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn lane_keeping_advances_at_constant_speed_on_its_own_reference() {
        let mut d = DriverSpec::LaneKeeping { speed: None }.build(&Params::default());
        let (x1, y1, _, speed) = pose(d.step(&snapshot(0.0, 0.0, 0.0, 13.0), 0.05).unwrap());
        // A report that drifted must not move the reference.
        let (x2, y2, _, _) = pose(d.step(&snapshot(0.05, 5.0, 0.4, 1.0), 0.05).unwrap());
        assert!((x1 - 0.65).abs() < 1e-12 && y1 == 0.0 && speed == 13.0);
        assert!((x2 - 1.3).abs() < 1e-12 && y2 == 0.0);
    }

    #[test]
    fn scripted_lane_change_ends_one_offset_over() {
        let mut d = DriverSpec::ScriptedLaneChange {
            start_time: 0.5,
            duration: 2.0,
            lateral_offset: 3.5,
        }
        .build(&Params::default());
        let mut last = None;
        let mut max_psi: f64 = 0.0;
        for k in 0..100 {
            let t = 0.05 * k as f64;
            let (_, y, psi, _) = pose(d.step(&snapshot(t, 0.0, 0.0, 10.0), 0.05).unwrap());
            if t + 0.05 < 0.5 {
                assert_eq!(y, 0.0);
            }
            max_psi = max_psi.max(psi);
            last = Some(y);
        }
        assert!((last.unwrap() - 3.5).abs() < 1e-9);
        // peak slope: D pi / (2 T v) = 3.5 pi / 40
        assert!((max_psi - (3.5 * std::f64::consts::PI / 40.0).atan()).abs() < 1e-3);
    }

    #[test]
    fn driver_specs_check_and_serialise() {
        assert!(DriverSpec::LaneKeeping { speed: Some(-1.0) }
            .check()
            .is_err());
        assert!(DriverSpec::LaneKeeping { speed: Some(3.0) }.check().is_ok());
        let json = serde_json::to_string(&DriverSpec::Sumo).unwrap();
        assert_eq!(json, r#"{"kind":"sumo"}"#);
    }
}
