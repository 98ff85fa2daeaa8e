//! The constant-speed world (the paper's assumptions, Section V-A): the other vehicles keep
//! their lane and speed; the ego goes exactly where its driver commands. In process, no SUMO.

use super::{Collision, EgoCommand, Snapshot, World};
use crate::geometry::Vehicle;
use crate::motion::Road;
use crate::params::{Network, PaperCase, Params};
use crate::road::RoadLayout;
use std::sync::Arc;

/// A constant-speed scene: the road, the ego and the other vehicles at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The road along +x, its own frame (s = x, d = y: lanes below y = 0, as the built-in
    /// SUMO networks have them), which every driver converts into.
    pub layout: Arc<RoadLayout>,
    /// The ego's initial pose and speed.
    pub ego: Vehicle,
    /// The other vehicles' initial poses and speeds.
    pub others: Vec<Vehicle>,
}

impl Scene {
    /// The straight road the cores see at the start.
    pub fn road(&self) -> Road {
        self.layout.road_at(0.0)
    }

    /// A Table II case on a built-in network, from `params.scenario` (the same geometry
    /// as the SUMO route files): the ego at x = 0 on the centre of lane 0.
    pub fn paper(case: PaperCase, network: Network, params: &Params) -> Self {
        let s = &params.scenario;
        // Lanes drawn from the built-in networks' run-in to well past the farthest a
        // 600 s run can go; the frame itself has no end.
        let layout =
            RoadLayout::straight(network.lane_width(), network.lane_count(), -200.0, 25_000.0);
        let road = layout.road_at(0.0);
        let ego_length = params.vehicle.length;
        let others = s
            .table_ii()
            .iter()
            .map(|v| Vehicle {
                id: v.id.to_string(),
                x: s.centre_offset(v.gap, ego_length),
                y: road.lane_centre(v.lane),
                psi: 0.0,
                speed: v.speed,
                lane: v.lane,
                length: s.vehicle_length,
                width: s.vehicle_width,
            })
            .collect();
        Scene {
            layout: Arc::new(layout),
            ego: Vehicle {
                id: "ego".into(),
                x: 0.0,
                y: road.lane_centre(0),
                psi: 0.0,
                speed: case.ego_speed(s),
                lane: 0,
                length: ego_length,
                width: params.vehicle.width,
            },
            others,
        }
    }
}

/// The world's refusal: it has no traffic model to drive the ego with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the constant-speed world cannot drive the ego (use the sumo world for SUMO's own model)")]
pub struct CannotDrive;

/// A running constant-speed world.
#[derive(Debug, Clone)]
pub struct ConstantSpeedWorld {
    scene: Scene,
    dt: f64,
    state: Option<Snapshot>,
}

impl ConstantSpeedWorld {
    /// The world of `scene`, stepped every `dt` seconds.
    pub fn new(scene: Scene, dt: f64) -> Self {
        ConstantSpeedWorld {
            scene,
            dt,
            state: None,
        }
    }

    fn snapshot(&self, t: f64, ego: Vehicle, others: Vec<Vehicle>) -> Snapshot {
        let body = ego.footprint();
        let collisions = others
            .iter()
            .filter(|o| body.overlaps(&o.footprint()))
            .map(|o| Collision {
                t,
                collider: ego.id.clone(),
                victim: o.id.clone(),
                kind: "overlap".into(),
                collider_speed: ego.speed,
                victim_speed: o.speed,
            })
            .collect();
        Snapshot {
            t,
            ego,
            others,
            road: self.scene.layout.clone(),
            sumo_lane: None,
            collisions,
            ego_desired_speed: None,
        }
    }
}

impl World for ConstantSpeedWorld {
    type Error = CannotDrive;

    fn start(&mut self) -> Result<Snapshot, CannotDrive> {
        let first = self.snapshot(0.0, self.scene.ego.clone(), self.scene.others.clone());
        self.state = Some(first.clone());
        Ok(first)
    }

    fn step(&mut self, command: &EgoCommand) -> Result<Option<Snapshot>, CannotDrive> {
        let Some(state) = self.state.take() else {
            return Ok(None);
        };
        let EgoCommand::Pose { x, y, psi, speed } = *command else {
            return Err(CannotDrive);
        };
        let ego = Vehicle {
            x,
            y,
            psi,
            speed,
            // The scene's road is its own frame: (x, y) is (s, d).
            lane: self.scene.layout.lane_of(x, y),
            ..state.ego
        };
        let others = state
            .others
            .into_iter()
            .map(|o| {
                let (x, y) = (
                    o.x + o.speed * o.psi.cos() * self.dt,
                    o.y + o.speed * o.psi.sin() * self.dt,
                );
                Vehicle {
                    x,
                    y,
                    lane: self.scene.layout.lane_of(x, y),
                    ..o
                }
            })
            .collect();
        let next = self.snapshot(state.t + self.dt, ego, others);
        self.state = Some(next.clone());
        Ok(Some(next))
    }

    fn close(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::ControllerKind;
    use crate::record::summarise;
    use crate::world::{simulate, DriverSpec, LoopError};
    use std::ops::ControlFlow;

    fn run_medium(
        kind: ControllerKind,
        stop_at: Option<f64>,
    ) -> Result<crate::world::Outcome, LoopError<CannotDrive>> {
        let params = Params::default();
        let scene = Scene::paper(PaperCase::Medium, Network::TwoLane, &params);
        let mut world = ConstantSpeedWorld::new(scene, params.cosim.step_length);
        let mut driver = DriverSpec::Pilot {
            controller: kind,
            fixed_rho: None,
            lane_rule: Default::default(),
        }
        .build(&params);
        simulate(&mut world, driver.as_mut(), &params, 20.0, &mut |s, _| {
            if stop_at.is_some_and(|t| s.t >= t - 1e-9) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
    }

    #[test]
    fn table_ii_gaps_are_bumper_to_bumper() {
        let params = Params::default();
        let s = Scene::paper(PaperCase::Medium, Network::TwoLane, &params);
        let ego = s.ego.footprint();
        let gap = |id: &str| {
            let o = s.others.iter().find(|o| o.id == id).unwrap();
            ego.longitudinal_gap(&o.footprint())
        };
        assert!((gap("preceding") - 35.0).abs() < 1e-12);
        assert!((gap("leader") - 5.0).abs() < 1e-12);
        assert!((gap("follower") - 20.0).abs() < 1e-12);
        assert_eq!(s.ego.speed, 13.0);
    }

    #[test]
    fn steps_are_timed_and_the_others_keep_their_speed() {
        let out = run_medium(ControllerKind::CdtApfMpc, None).unwrap();
        let trace = &out.trace;
        assert_eq!(trace.len(), 400);
        for w in trace.windows(2) {
            assert!((w[1].t - w[0].t - 0.05).abs() < 1e-9);
            assert!(w[1].ego.state.x > w[0].ego.state.x, "the ego moves forward");
            for (a, b) in w[0].others.iter().zip(&w[1].others) {
                assert_eq!(a.y, b.y);
                assert!((b.x - a.x - a.speed * 0.05).abs() < 1e-9);
            }
            assert_eq!(w[0].sync_error_m, Some(0.0), "the world is the command");
        }
        assert_eq!(summarise(trace).collisions, 0);
    }

    #[test]
    fn the_caller_can_stop_the_run() {
        let out = run_medium(ControllerKind::ApfMpc, Some(1.0));
        assert!(matches!(out, Err(LoopError::Stopped)));
    }

    /// The constant-speed world, failing at its step `at` (0-based).
    struct FailsAt {
        inner: ConstantSpeedWorld,
        steps: usize,
        at: usize,
    }

    impl World for FailsAt {
        type Error = CannotDrive;
        fn start(&mut self) -> Result<Snapshot, CannotDrive> {
            self.inner.start()
        }
        fn step(&mut self, command: &EgoCommand) -> Result<Option<Snapshot>, CannotDrive> {
            if self.steps == self.at {
                return Err(CannotDrive);
            }
            self.steps += 1;
            self.inner.step(command)
        }
        fn close(&mut self) {}
    }

    fn pilot(params: &Params) -> Box<dyn crate::world::EgoDriver> {
        DriverSpec::Pilot {
            controller: ControllerKind::CdtApfMpc,
            fixed_rho: None,
            lane_rule: Default::default(),
        }
        .build(params)
    }

    #[test]
    fn a_world_that_fails_at_a_step_ends_the_run_with_its_record_up_to_it() {
        let params = Params::default();
        let scene = Scene::paper(PaperCase::Medium, Network::TwoLane, &params);
        let mut world = FailsAt {
            inner: ConstantSpeedWorld::new(scene, params.cosim.step_length),
            steps: 0,
            at: 30,
        };
        let mut driver = pilot(&params);
        let out = simulate(&mut world, driver.as_mut(), &params, 20.0, &mut |_, _| {
            ControlFlow::Continue(())
        })
        .unwrap();
        assert_eq!(out.end, crate::record::EndReason::Failed);
        // Thirty good steps and the one that failed, its decision kept.
        assert_eq!(out.trace.len(), 31);
        assert!(out.trace[30].decision.is_some());
        let f = out.failure.expect("the failure is recorded");
        assert_eq!((f.part, f.step), (crate::record::FailedPart::World, 30));
        assert!((f.t - 1.5).abs() < 1e-9, "{f:?}");
        assert!((f.x - out.trace[30].ego.state.x).abs() < 1e-9);
        assert!(f.command.is_some());
        assert!(f.to_string().contains("at step 30"), "{f}");
    }

    #[test]
    fn the_end_of_the_route_ends_the_run_as_arrived() {
        let params = Params::default();
        let mut scene = Scene::paper(PaperCase::Medium, Network::TwoLane, &params);
        let mut layout = (*scene.layout).clone();
        let end = scene.ego.x + 100.0;
        layout.route_end = Some(end);
        scene.layout = std::sync::Arc::new(layout);
        let mut world = ConstantSpeedWorld::new(scene, params.cosim.step_length);
        let mut driver = pilot(&params);
        let out = simulate(&mut world, driver.as_mut(), &params, 20.0, &mut |_, _| {
            ControlFlow::Continue(())
        })
        .unwrap();
        assert_eq!(out.end, crate::record::EndReason::Arrived);
        let last = out.trace.last().unwrap();
        let front = last.ego.road.s + 0.5 * last.ego.length;
        assert!(front < end && front > end - 2.0, "front {front}, end {end}");
        let t = out.t_arrived.unwrap();
        assert!((t - last.t - params.cosim.step_length).abs() < 1e-9, "{t}");
    }

    #[test]
    fn an_overlap_is_a_collision_and_sumo_driving_is_refused() {
        let params = Params::default();
        let mut scene = Scene::paper(PaperCase::Medium, Network::TwoLane, &params);
        scene.others[0].x = 2.0;
        let mut world = ConstantSpeedWorld::new(scene, 0.05);
        let first = world.start().unwrap();
        assert_eq!(first.collisions.len(), 1);
        assert_eq!(first.collisions[0].partner_of("ego"), Some("preceding"));
        assert_eq!(world.step(&EgoCommand::WorldDrives), Err(CannotDrive));
    }
}
