//! The two controllers over the one MPC core of [`super::mpc`]:
//! - CDT-APF-MPC (Section IV): the repulsive field of Eq. (10) on the CDT corridor's
//!   bounds, rebuilt every step, plus the speed term H (v_x - v_target)^2;
//! - APF-MPC (the baseline of Section V-B): the same field on the road edges, plus an
//!   attractive field from the speed difference to the target vehicle. We take the
//!   classic quadratic attractive potential (v_x - v_target)^2 with its own weight
//!   (`field.apf_attractive_weight`); the paper gives no formula.
//!
//! Everything else (model, horizons, lateral target, yaw, heading and input terms,
//! solver, fallbacks) is shared.
//!
//! Fallbacks (never a panic):
//! - no corridor (CDT only): keep the current lane, field on that lane's edges, no
//!   speeding up; the output says why there was no corridor, so the decision can fall
//!   back to lane keeping;
//! - the QP fails: the previous plan shifted by one step, or, without one, hold the
//!   steering and brake at `mpc.fallback_decel`;
//! - a non-finite state: steer straight and brake.

use super::corridor::{Corridor, CorridorError, CorridorSettings};
use super::field::{repulsive_at, Bounds, FieldValue};
use super::model::{EgoState, Input};
use super::mpc::{self, CostSpec, FloorLeader, QpStatus};
use super::{Manoeuvre, MotionConfig, Obstacle, Road};
use crate::geometry::in_the_way_across;
use serde::{Deserialize, Serialize};

/// Which controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ControllerKind {
    /// The paper's CDT-APF-MPC.
    CdtApfMpc,
    /// The APF-MPC baseline.
    ApfMpc,
}

impl ControllerKind {
    /// Every controller, in the order lcsim lists them.
    pub const ALL: [ControllerKind; 2] = [ControllerKind::CdtApfMpc, ControllerKind::ApfMpc];

    /// `cdt-apf-mpc` or `apf-mpc` (as requests and route-file params name them).
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::CdtApfMpc => "cdt-apf-mpc",
            ControllerKind::ApfMpc => "apf-mpc",
        }
    }

    /// The controller `name` names, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Why the command is not the MPC's answer to the request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Fallback {
    /// No corridor for the requested manoeuvre: the command keeps the current lane.
    NoCorridor(CorridorError),
    /// The QP failed (Clarabel status given): the previous plan, shifted.
    ShiftedPlan {
        /// Clarabel's status of the failed solve.
        status: String,
    },
    /// The QP failed and there was no previous plan: hold the steering and brake.
    Braking {
        /// Clarabel's status of the failed solve.
        status: String,
    },
    /// The ego state was not finite: steer straight and brake.
    InvalidState,
}

/// One control step's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControlOutput {
    /// The command to apply now: delta_f (rad), a_x (m/s^2).
    pub input: Input,
    /// The planned inputs u_0 .. u_{H_c-1} (the first one is `input`).
    pub planned: Vec<Input>,
    /// Predicted states x_0 .. x_{H_p} under the plan.
    pub predicted: Vec<EgoState>,
    /// The corridor used (CDT-APF-MPC with a corridor only).
    pub corridor: Option<Corridor>,
    /// Set when the command is a fallback.
    pub fallback: Option<Fallback>,
    /// Status of the (last) QP; `None` when no QP was solved.
    pub solve_status: Option<QpStatus>,
    /// Interior-point iterations spent this step.
    pub qp_iterations: u32,
    /// SQP iterations done this step.
    pub sqp_iterations: u32,
    /// Cost (sum of squared residuals) of the plan, when the QP succeeded.
    pub cost: Option<f64>,
    /// Eq. (10) and its gradient at the ego's position on the bounds the controller used
    /// (the corridor, the road edges, or the fallback lane); `None` for an invalid state.
    pub field: Option<FieldValue>,
}

/// A controller and its memory (the previous plan, for the warm guess and the fallback).
#[derive(Debug, Clone)]
pub struct Controller {
    kind: ControllerKind,
    cfg: MotionConfig,
    plan: Vec<Input>,
    workspace: mpc::QpWorkspace,
}

impl Controller {
    /// A controller of `kind` with no previous plan.
    pub fn new(kind: ControllerKind, cfg: MotionConfig) -> Self {
        Self {
            kind,
            cfg,
            plan: Vec::new(),
            workspace: mpc::QpWorkspace::default(),
        }
    }

    /// The motion parameters it runs with.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// The plan of the last step (H_c inputs; empty before the first step).
    pub fn previous_plan(&self) -> &[Input] {
        &self.plan
    }

    /// Restore a previous plan (e.g. from a trace); ignored unless it has H_c inputs.
    pub fn set_previous_plan(&mut self, plan: Vec<Input>) {
        if plan.len() == self.cfg.mpc.hc {
            self.plan = plan.iter().map(|u| mpc::clip_input(&self.cfg, u)).collect();
        }
    }

    /// The corridor this controller would use for `manoeuvre` (CDT-APF-MPC's, whatever
    /// the kind).
    pub fn corridor(
        &self,
        ego: &EgoState,
        obstacles: &[Obstacle],
        road: &Road,
        manoeuvre: &Manoeuvre,
    ) -> Result<Corridor, CorridorError> {
        let settings = CorridorSettings {
            corridor: &self.cfg.corridor,
            vehicle: &self.cfg.vehicle,
            d_o: self.cfg.d_o,
            refine_max_area: None,
        };
        Corridor::build(ego, obstacles, road, manoeuvre, &settings)
    }

    /// One control step: corridor (CDT only), field, QP assembly and solve.
    ///
    /// `u_prev` is the input applied over the last period (Eq. (13e)); `v_target` the
    /// target vehicle's speed (or the desired speed).
    pub fn step(
        &mut self,
        ego: &EgoState,
        u_prev: &Input,
        obstacles: &[Obstacle],
        road: &Road,
        manoeuvre: &Manoeuvre,
        v_target: f64,
    ) -> ControlOutput {
        let hc = self.cfg.mpc.hc;
        let u_prev = mpc::clip_input(&self.cfg, u_prev);
        if !ego.is_finite() {
            self.plan.clear();
            let u = mpc::clip_input(&self.cfg, &Input::new(0.0, -self.cfg.mpc.fallback_decel));
            return ControlOutput {
                input: u,
                planned: vec![u; hc],
                predicted: vec![*ego],
                corridor: None,
                fallback: Some(Fallback::InvalidState),
                solve_status: None,
                qp_iterations: 0,
                sqp_iterations: 0,
                cost: None,
                field: None,
            };
        }
        let v_target = if v_target.is_finite() {
            v_target.max(0.0)
        } else {
            ego.vx.max(0.0)
        };

        // The field's bounds, the lateral target and the speed target.
        let mut corridor = None;
        let mut fallback = None;
        let mut y_target = road.lane_centre(
            manoeuvre
                .target_lane()
                .min(road.lane_count.saturating_sub(1)),
        );
        let mut v_goal = v_target;
        let weight_speed = match self.kind {
            ControllerKind::CdtApfMpc => self.cfg.mpc.weight_speed,
            ControllerKind::ApfMpc => self.cfg.field.apf_attractive_weight,
        };
        let band = match self.kind {
            ControllerKind::CdtApfMpc => match self.corridor(ego, obstacles, road, manoeuvre) {
                Ok(c) => {
                    corridor = Some(c);
                    None
                }
                Err(e) => {
                    let lane = road.lane_of(ego.y);
                    let b = road.lane_band(lane);
                    y_target = road.lane_centre(lane);
                    v_goal = v_target.min(ego.vx.max(0.0));
                    fallback = Some(Fallback::NoCorridor(e));
                    Some((b[0], b[1]))
                }
            },
            ControllerKind::ApfMpc => Some((road.y_min, road.y_max)),
        };
        // The target region moves with its vehicle (see `corridor.moving_target`); without
        // one it lies `corridor.free_lookahead` ahead of the ego and moves with the ego.
        // Read fixed in the road instead, the snapshot's box of a car ahead in the lane the
        // ego leaves (driving as fast as the ego) came nearer over the horizon than the car
        // itself, and the ego braked at 5 m/s^2 as a return to the right lane began
        // (`lcsim report --seeds 0..2000`: seeds 73, 240, 1643; 1643's follower then
        // braked at 4.1 m/s^2). The other vehicles' boxes still move at their own speeds.
        let frame_speed = manoeuvre
            .target_vehicle()
            .and_then(|i| obstacles.get(i))
            .map(|o| o.speed * o.psi.cos())
            .filter(|v| v.is_finite())
            .unwrap_or(ego.vx.max(0.0));
        let bounds = match (&corridor, band) {
            (Some(c), _) if self.cfg.corridor.moving_target => Bounds::CorridorInTime {
                corridor: c,
                frame_speed,
            },
            (Some(c), _) => Bounds::Corridor(c),
            (None, Some((y_low, y_up))) => Bounds::Band { y_low, y_up },
            (None, None) => Bounds::Band {
                y_low: road.y_min,
                y_up: road.y_max,
            },
        };
        let field = Some(repulsive_at(
            &self.cfg.field,
            self.cfg.vehicle.width,
            &bounds,
            ego.x,
            ego.y,
            0.0,
        ));
        // The lane-change floor (`mpc.lane_change_floor`): the vehicles ahead in the target
        // lane and those the ego's body still overlaps across the road, CDT-APF-MPC only.
        let floor: Vec<FloorLeader> = match *manoeuvre {
            Manoeuvre::LaneChange { to_lane, .. }
                if self.kind == ControllerKind::CdtApfMpc && self.cfg.mpc.lane_change_floor =>
            {
                let [lo, hi] = road.lane_band(to_lane.min(road.lane_count.saturating_sub(1)));
                let ego_width = self.cfg.vehicle.width;
                obstacles
                    .iter()
                    .filter(|o| o.x > ego.x)
                    .filter(|o| {
                        (lo..hi).contains(&o.y)
                            || in_the_way_across(o.y - ego.y, ego_width, o.width)
                    })
                    .map(|o| FloorLeader {
                        x_contact: o.x - 0.5 * o.length - 0.5 * self.cfg.vehicle.length,
                        speed: o.speed * o.psi.cos(),
                        accel: o.accel.min(0.0),
                    })
                    .filter(|l| l.x_contact.is_finite() && l.speed.is_finite())
                    .collect()
            }
            _ => Vec::new(),
        };
        let cost = CostSpec {
            floor: &floor,
            bounds,
            y_target,
            v_target: v_goal,
            weight_speed,
            road_curvature: road.curvature,
            lateral_accel_prev: Some(super::model::lateral_acceleration(
                &self.cfg.vehicle,
                &ego.to_array(),
                &u_prev.to_array(),
            )),
        };

        // Guess: the previous plan shifted by one step, or u_prev held.
        let guess: Vec<Input> = if self.plan.len() == hc {
            let mut g: Vec<Input> = self.plan[1..].to_vec();
            g.push(self.plan[hc - 1]);
            g
        } else {
            vec![u_prev; hc]
        };

        match mpc::solve(&self.cfg, &cost, ego, &guess, &mut self.workspace) {
            Ok(sol) => {
                self.plan = sol.inputs.clone();
                ControlOutput {
                    input: sol.inputs[0],
                    planned: sol.inputs,
                    predicted: sol.predicted,
                    corridor,
                    fallback,
                    solve_status: Some(sol.status),
                    qp_iterations: sol.qp_iterations,
                    sqp_iterations: sol.sqp_iterations,
                    cost: Some(sol.cost),
                    field,
                }
            }
            Err(failure) => {
                let (planned, fb) = if self.plan.len() == hc {
                    (
                        guess,
                        Fallback::ShiftedPlan {
                            status: failure.status,
                        },
                    )
                } else {
                    let u = mpc::clip_input(
                        &self.cfg,
                        &Input::new(u_prev.delta_f, -self.cfg.mpc.fallback_decel),
                    );
                    (
                        vec![u; hc],
                        Fallback::Braking {
                            status: failure.status,
                        },
                    )
                };
                let planned: Vec<Input> = planned
                    .iter()
                    .map(|u| mpc::clip_input(&self.cfg, u))
                    .collect();
                self.plan = planned.clone();
                ControlOutput {
                    input: planned[0],
                    predicted: mpc::simulate(&self.cfg, ego, &planned, road.curvature),
                    planned,
                    corridor,
                    fallback: Some(fb),
                    solve_status: Some(QpStatus::Failed),
                    qp_iterations: failure.qp_iterations,
                    sqp_iterations: 1,
                    cost: None,
                    field,
                }
            }
        }
    }
}
