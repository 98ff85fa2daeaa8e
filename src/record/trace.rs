//! The record of a run: one [`TraceStep`] per step of the loop, whatever the world or the
//! driver, and the [`Progress`] a running run reports.

use crate::decision::{DecisionOutput, Neighbour};
use crate::geometry::{Footprint, Vehicle};
use crate::motion::{EgoState, Input};
use crate::road::RoadPose;
use serde::{Deserialize, Serialize};

/// The ego at one step: the state of the 3-DOF model (centre of mass, SI, network
/// coordinates) and the inputs
/// applied from this step on, flattened into one JSON object. For an ego the world drives,
/// the state is the world's (v_y = 0, the yaw rate from the heading's finite difference)
/// and the inputs are 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoSample {
    /// x, y, psi, v_x, v_y, r.
    #[serde(flatten)]
    pub state: EgoState,
    /// delta_f, a_x.
    #[serde(flatten)]
    pub input: Input,
    /// The same pose in the road's own frame (s along the route, d from the reference line,
    /// heading relative to the road; see `crate::road`).
    pub road: RoadPose,
    /// Lane under the ego's centre (0 = rightmost), from the road's geometry: the same
    /// definition in every world.
    pub lane: usize,
    /// Body length (m).
    pub length: f64,
    /// Body width (m).
    pub width: f64,
}

impl EgoSample {
    /// The ego's rectangle.
    pub fn footprint(&self) -> Footprint {
        let s = &self.state;
        Footprint::new(s.x, s.y, s.psi, self.length, self.width)
    }
}

/// The edge of SUMO lane `lane_id` (a lane id is `<edge id>_<index>`, and edge ids may
/// hold `_`), or None for a lane inside a junction (`:`...), which belongs to no edge of a
/// route.
pub fn edge_of_lane(lane_id: &str) -> Option<&str> {
    (!lane_id.starts_with(':')).then(|| lane_id.rsplit_once('_').map_or(lane_id, |(e, _)| e))
}

/// Where SUMO itself has the ego (the cross-check of lcsim's own lane geometry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SumoLane {
    /// SUMO's lane id (the lane under the front bumper, SUMO's reference point).
    pub id: String,
    /// That lane's index on its edge (0 = rightmost).
    pub index: usize,
    /// Offset of the front bumper from that lane's centre line (m, positive = left):
    /// SUMO's lateral lane position.
    pub lateral_offset: f64,
    /// Width of that lane (m).
    pub width: f64,
}

/// The safe corridor as the controller used it (the road frame: x is s, the bounds are d):
/// its bound sampled along the road, and, every `corridor.trace_every` steps, the
/// triangulation and the branch of Algorithm 1 (Fig. 8b-d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorridorSample {
    /// Sample abscissae (m): the channel's outline vertices (two at one x where it steps),
    /// or the free-space bound's evenly spaced rays.
    pub x: Vec<f64>,
    /// Lower bound y_low(x) (m).
    pub lower: Vec<f64>,
    /// Upper bound y_up(x) (m).
    pub upper: Vec<f64>,
    /// Which bound: `channel` or `free_space` (absent in traces from before the channel).
    #[serde(default)]
    pub bound: Option<crate::motion::corridor::BoundKind>,
    /// Why the channel was refused and the free-space bound used instead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel_refused: Option<String>,
    /// The branch T_s .. T_f, vertex triples (m); empty between recorded steps.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub triangles: Vec<[[f64; 2]; 3]>,
    /// Every free triangle of the triangulation, vertex triples (m); empty between
    /// recorded steps.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mesh: Vec<[[f64; 2]; 3]>,
}

/// Eq. (10) at the ego on the bounds its controller used: the value and the repulsive
/// force (minus the gradient), in the road frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldSample {
    /// P^r at the ego (1).
    pub value: f64,
    /// -dP^r/dx (1/m).
    pub force_x: f64,
    /// -dP^r/dy (1/m): positive pushes the ego to the left.
    pub force_y: f64,
}

/// One step of the loop: the state the driver was handed, what it decided, and what the
/// world made of its command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// Simulation time of the state (s).
    pub t: f64,
    /// The ego.
    pub ego: EgoSample,
    /// Every other vehicle, as the world reports it.
    pub others: Vec<Vehicle>,
    /// The decision and every quantity behind it; `None` for drivers without the decision
    /// core (SUMO's own model, lane keeping).
    pub decision: Option<DecisionOutput>,
    /// The desired speed the pilot drove by at this step (m/s): SUMO's for the vehicle on
    /// its lane, or its initial speed; None without the pilot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub desired_speed: Option<f64>,
    /// The pilot's preceding car, with its gap.
    pub preceding: Option<Neighbour>,
    /// The pilot's leader in the target lane.
    pub leader: Option<Neighbour>,
    /// The pilot's follower in the target lane.
    pub follower: Option<Neighbour>,
    /// How the pilot chose its target lane at this step (rule, candidates with P(LC), reason).
    #[serde(default)]
    pub lane_choice: Option<crate::pilot::LaneChoice>,
    /// The corridor the controller used.
    pub corridor: Option<CorridorSample>,
    /// The MPC's planned horizon: the predicted (x, y) of x_0 .. x_{H_p} (road frame).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plan: Vec<[f64; 2]>,
    /// Eq. (10) at the ego on the controller's bounds (Fig. 10b/c's repulsive force).
    #[serde(default)]
    pub field: Option<FieldSample>,
    /// Why the controller fell back (failed QP, no corridor), if it did.
    pub controller_fallback: Option<String>,
    /// Wall time of the driver's step (decision and control) (us).
    pub step_time_us: f64,
    /// Distance between the centre the driver commanded and where the world put it (m);
    /// `None` when the world drove the ego.
    pub sync_error_m: Option<f64>,
    /// Heading difference of the same (rad).
    pub sync_yaw_error_rad: Option<f64>,
    /// SUMO's own view of the ego's lane (SUMO world only).
    pub sumo_lane: Option<SumoLane>,
    /// Ids of the vehicles the ego collided with during this step (reported by the world:
    /// SUMO's collision detection, or the rectangles' overlap in the constant-speed world).
    pub collisions: Vec<String>,
}

/// Why a run stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The requested duration was simulated.
    Duration,
    /// The ego reached the end of its route (`t_arrived` in the summary).
    #[serde(alias = "ego_left")]
    Arrived,
    /// The driver or the world failed at a step (`failure` says what and where).
    Failed,
}

/// Which part of a run failed at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailedPart {
    /// The world (SUMO refused the pose, the ego left the road, SUMO failed).
    World,
    /// The ego's driver (the decision or the controller refused the state, an unusable
    /// command).
    Driver,
}

/// What failed, at which step and where: the record a failed run keeps with its trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepFailure {
    /// Which part failed.
    pub part: FailedPart,
    /// What went wrong, as that part reported it.
    pub message: String,
    /// 0-based index of the step that failed.
    pub step: usize,
    /// Simulation time of the state that step started from (s).
    pub t: f64,
    /// The ego's centre in network coordinates at that state (m).
    pub x: f64,
    /// m
    pub y: f64,
    /// The same in the road frame: distance along the route (m).
    pub s: f64,
    /// Offset from the reference line (m, positive = left).
    pub d: f64,
    /// SUMO's lane of the ego at that state (SUMO world).
    pub sumo_lane: Option<String>,
    /// Where the driver commanded the ego's centre for the step, if it got that far (and
    /// the world was not driving the ego).
    pub command: Option<CommandedPose>,
}

/// A pose the driver commanded: the ego's centre (m), heading (rad) and speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandedPose {
    /// m
    pub x: f64,
    /// m
    pub y: f64,
    /// rad
    pub psi: f64,
    /// m/s
    pub speed: f64,
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let part = match self.part {
            FailedPart::World => "the world",
            FailedPart::Driver => "the driver",
        };
        write!(
            f,
            "at step {} (t = {:.2} s) {part} failed: {} [the ego at ({:.2}, {:.2}), s = {:.1} m, d = {:.2} m",
            self.step, self.t, self.message, self.x, self.y, self.s, self.d
        )?;
        if let Some(lane) = &self.sumo_lane {
            write!(f, ", on SUMO lane {lane}")?;
        }
        f.write_str("]")
    }
}

/// Where a running run is, as the CLI's progress bar and the server's event stream show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Progress {
    /// 0-based index of the step just recorded.
    pub step: usize,
    /// Simulation time of that step (s).
    pub t: f64,
    /// The number of steps the run will take if the ego does not leave the road first.
    pub total_steps: usize,
    /// LC_intention at that step (false without the decision core).
    pub lc_intention: bool,
    /// LC_safety at that step.
    pub lc_safety: bool,
    /// The decision at that step (`lane_keep` without the decision core).
    #[schema(value_type = String, example = "lane_keep")]
    pub decision: crate::decision::Decision,
}

impl Progress {
    /// Steps of a run of `duration_s` at `step_length` (the loop's own count).
    pub fn total_steps(duration_s: f64, step_length: f64) -> usize {
        (duration_s / step_length).round().max(1.0) as usize
    }

    /// The progress of a run whose step `step` (0-based) produced `record`.
    pub fn of(record: &TraceStep, step: usize, total_steps: usize) -> Self {
        let d = record.decision.as_ref();
        Progress {
            step,
            t: record.t,
            total_steps,
            lc_intention: d.is_some_and(|d| d.lc_intention),
            lc_safety: d.is_some_and(|d| d.lc_safety),
            decision: d.map_or(crate::decision::Decision::LaneKeep, |d| d.decision),
        }
    }
}
