//! The CDT channel at the paper-medium decision instant (Table II, the constant-speed world
//! with the real decision core): its lower bound lifts the ego off its own lane and rises
//! towards the target lane, continuously in x and from step to step, and the field it
//! gives is far steeper at the ego than the baseline's field on the road edges.

use lcsim::params::PaperCase;
use lcsim::pilot::LaneRule;
use lcsim::record::{RunResult, TraceStep};
use lcsim::run::{execute, ControllerChoice, RunRequest, WorldKind};
use lcsim::world::Scenario;
use std::sync::atomic::AtomicBool;

fn run(controller: ControllerChoice) -> RunResult {
    let dir = tempfile::tempdir().unwrap();
    let req = RunRequest {
        scenario: Some(Scenario::paper(PaperCase::Medium).name()),
        world: WorldKind::Kinematic,
        controller,
        lane_rule: LaneRule::Free,
        duration_s: 10.0,
        ..RunRequest::default()
    };
    let run = req.validate().unwrap();
    execute(&run, None, dir.path(), &mut |_| {}, &AtomicBool::new(false))
        .unwrap()
        .result
}

/// The first step at which the lane change is decided.
fn decision_step(r: &RunResult) -> usize {
    let t = r.summary.t_decision.expect("a lane change is decided");
    r.trace.iter().position(|s| s.t >= t - 1e-9).unwrap()
}

/// The recorded bound at x, linear between the outline's samples.
fn lower_at(step: &TraceStep, x: f64) -> f64 {
    let c = step.corridor.as_ref().unwrap();
    let k = c.x.partition_point(|v| *v < x).clamp(1, c.x.len() - 1);
    let (x0, x1) = (c.x[k - 1], c.x[k]);
    if x1 - x0 < 1e-12 {
        return c.lower[k];
    }
    let u = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
    c.lower[k - 1] + u * (c.lower[k] - c.lower[k - 1])
}

#[test]
fn the_channel_at_the_decision_instant_lifts_the_ego_towards_the_target_lane() {
    let cdt = run(ControllerChoice::CdtApfMpc);
    let apf = run(ControllerChoice::ApfMpc);
    let k = decision_step(&cdt);
    let step = &cdt.trace[k];
    let c = step.corridor.as_ref().expect("a corridor at the decision");
    assert_eq!(
        c.bound,
        Some(lcsim::motion::corridor::BoundKind::Channel),
        "{:?}",
        c.channel_refused
    );
    // The triangulation and the branch are recorded at this step or within trace_every.
    let every = cdt.params.corridor.trace_every;
    assert!(cdt.trace[k..k + every].iter().any(|s| s
        .corridor
        .as_ref()
        .is_some_and(|c| !c.triangles.is_empty() && !c.mesh.is_empty())));

    // Road frame: the left road edge is d = 0, the right one -7 on two 3.5 m lanes; the
    // ego is on lane 0's centre, the target lane's centre is d = -1.75.
    let (right_edge, lane_line, target) = (-7.0, -3.5, -1.75);
    let (s, d) = (step.ego.road.s, step.ego.road.d);
    let at_ego = lower_at(step, s);
    assert!(
        at_ego > right_edge + 0.5 && at_ego < d,
        "the lower bound at the ego ({at_ego}) is well above the road's edge and below the ego"
    );
    // It rises, never falls, from the ego to the target region, and ends above the lane
    // line (the target region's lower side).
    for w in c.lower.windows(2) {
        assert!(w[1] >= w[0] - 1e-9, "{:?}", c.lower);
    }
    let end = *c.lower.last().unwrap();
    assert!(end > lane_line && end < target, "{end}");
    // Continuous in x: no vertical step in the lower bound (two samples at one x agree).
    for (w, l) in c.x.windows(2).zip(c.lower.windows(2)) {
        if (w[1] - w[0]).abs() < 1e-9 {
            assert!((l[1] - l[0]).abs() < 1e-9, "a step at x = {}", w[0]);
        }
    }
    // Continuous from step to step while the ego moves over: the bound under the ego moves
    // by about as much as the ego does.
    for pair in cdt.trace[k..k + 20].windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let moved = (b.ego.road.d - a.ego.road.d).abs();
        let jump = (lower_at(b, b.ego.road.s) - lower_at(a, a.ego.road.s)).abs();
        assert!(jump <= moved + 0.05, "t = {}: {jump} vs {moved}", b.t);
    }

    // The field at the ego: the channel's pushes the ego towards the target lane far
    // harder than the road edges' field of the baseline at its decision instant.
    let f = step.field.unwrap();
    let b = apf.trace[decision_step(&apf)].field.unwrap();
    assert!(f.force_y > 0.0 && b.force_y > 0.0, "{f:?} {b:?}");
    println!("CDT field {f:?}\nAPF field {b:?}");
    // The lateral slope of the field itself, dP/dy: several times the baseline's ...
    assert!(f.force_y > 4.0 * b.force_y, "{f:?} vs {b:?}");
    // ... and of the cost term the MPC minimises, d(R P^2)/dy = 2 R P dP/dy: more than an
    // order of magnitude.
    let cost_slope = |v: &lcsim::record::FieldSample| 2.0 * v.value * v.force_y;
    assert!(
        cost_slope(&f) > 10.0 * cost_slope(&b),
        "{} vs {}",
        cost_slope(&f),
        cost_slope(&b)
    );
}

#[test]
fn after_the_lane_change_the_ego_tracks_the_leader_it_changed_behind() {
    // Table II: the ego starts at 13 m/s, the leader drives at 14 m/s. Once settled behind
    // it, the leader is the ego's target vehicle (not its own initial speed).
    let r = run(ControllerChoice::CdtApfMpc);
    let done = r
        .summary
        .t_lane_change_done
        .expect("the lane change settles");
    let last = r.trace.last().unwrap();
    assert!(last.t > done + 3.0);
    let leader = last.others.iter().find(|o| o.id == "leader").unwrap();
    assert_eq!(
        last.preceding.as_ref().map(|p| p.id.as_str()),
        Some("leader")
    );
    assert!(
        (last.ego.state.vx - leader.speed).abs() < 0.1,
        "{} vs {}",
        last.ego.state.vx,
        leader.speed
    );
}
