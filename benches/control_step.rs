//! One whole control step (corridor + field + QP assembly + solve) per controller, on the
//! Table II geometry part-way through a lane change (a warm previous plan, as in the loop).
//!
//! Besides criterion's estimates, prints the median / p95 / p99 of single-step timings
//! over a closed-loop run (each step a different state), which is what a real-time loop
//! sees.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use lcsim::motion::field::Bounds;
use lcsim::motion::mpc::{self, CostSpec};
use lcsim::motion::{
    Controller, ControllerKind, EgoState, Input, Manoeuvre, MotionConfig, Obstacle, Road,
};
use lcsim::params::{Network, PaperCase, Params};
use lcsim::world::constant_speed::Scene;
use std::time::Instant;

/// Table II (paper-medium) as the motion core sees it.
struct MotionScene {
    road: Road,
    ego: EgoState,
    others: Vec<Obstacle>,
    leader: usize,
}

fn table_ii() -> MotionScene {
    let scene = Scene::paper(PaperCase::Medium, Network::TwoLane, &Params::default());
    let others: Vec<Obstacle> = scene
        .others
        .iter()
        .map(|v| Obstacle {
            x: v.x,
            y: v.y,
            psi: v.psi,
            length: v.length,
            width: v.width,
            speed: v.speed,
            accel: 0.0,
        })
        .collect();
    MotionScene {
        road: scene.road(),
        ego: EgoState::straight(scene.ego.x, scene.ego.y, scene.ego.speed),
        leader: scene.others.iter().position(|v| v.id == "leader").unwrap(),
        others,
    }
}

fn lane_change(sc: &MotionScene) -> Manoeuvre {
    Manoeuvre::LaneChange {
        from_lane: 0,
        to_lane: 1,
        leader: Some(sc.leader),
    }
}

/// Per-step wall times (µs) over a 10 s closed-loop forced lane change.
fn closed_loop_timings(kind: ControllerKind, cfg: &MotionConfig) -> Vec<f64> {
    let cfg = cfg.clone();
    let sc = table_ii();
    let m = lane_change(&sc);
    // Time each step of the loop as it runs (the controller carries its plan along).
    let mut c = Controller::new(kind, cfg.clone());
    let mut ego = sc.ego;
    let mut others = sc.others.clone();
    let mut u = Input::default();
    let mut times = Vec::new();
    for _ in 0..200 {
        let t0 = Instant::now();
        let out = c.step(&ego, &u, &others, &sc.road, &m, 14.0);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        u = out.input;
        ego = out.predicted[1];
        for o in others.iter_mut() {
            o.x += o.speed * cfg.mpc.ts;
        }
    }
    times
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn bench(c: &mut Criterion) {
    // `cargo test --all-targets` runs benches once in test mode (no `--bench`): skip the
    // long timing runs there.
    let timing = std::env::args().any(|a| a == "--bench");
    // The comfort rows screened (the default), all of them in every QP, and none.
    let mut all_rows = MotionConfig::default();
    all_rows.comfort.screened_rows = 1000;
    let mut no_rows = MotionConfig::default();
    no_rows.comfort.enabled = false;
    let variants = [
        ("", MotionConfig::default()),
        (" (every comfort row in every QP)", all_rows),
        (" (no comfort rows)", no_rows),
    ];
    for kind in [ControllerKind::CdtApfMpc, ControllerKind::ApfMpc] {
        for (label, cfg) in &variants {
            let mut all = Vec::new();
            for _ in 0..if timing { 10 } else { 1 } {
                all.extend(closed_loop_timings(kind, cfg));
            }
            all.sort_by(|a, b| a.total_cmp(b));
            println!(
                "{kind:?}{label} closed-loop step times over {} steps: median {:.1} us, p95 {:.1} us, p99 {:.1} us, max {:.1} us",
                all.len(),
                percentile(&all, 0.5),
                percentile(&all, 0.95),
                percentile(&all, 0.99),
                all[all.len() - 1]
            );
        }

        let cfg = MotionConfig::default();
        let sc = table_ii();
        let m = lane_change(&sc);
        let mut ctl = Controller::new(kind, cfg);
        // Warm up to mid-manoeuvre state for a representative step.
        let mut ego = sc.ego;
        let mut others = sc.others.clone();
        let mut u = Input::default();
        for _ in 0..10 {
            let out = ctl.step(&ego, &u, &others, &sc.road, &m, 14.0);
            u = out.input;
            ego = out.predicted[1];
            for o in others.iter_mut() {
                o.x += o.speed * 0.05;
            }
        }
        let plan = ctl.previous_plan().to_vec();
        c.bench_function(&format!("control_step/{kind:?}"), |b| {
            b.iter(|| {
                ctl.set_previous_plan(plan.clone());
                black_box(ctl.step(black_box(&ego), &u, &sc.others, &sc.road, &m, 14.0))
            })
        });
    }
}

/// The parts of a CDT-APF-MPC step on their own: corridor, QP assembly, QP solve.
fn bench_parts(c: &mut Criterion) {
    let cfg = MotionConfig::default();
    let sc = table_ii();
    let m = lane_change(&sc);
    let ctl = Controller::new(ControllerKind::CdtApfMpc, cfg.clone());
    c.bench_function("parts/corridor", |b| {
        b.iter(|| black_box(ctl.corridor(black_box(&sc.ego), &sc.others, &sc.road, &m)))
    });
    let corridor = ctl.corridor(&sc.ego, &sc.others, &sc.road, &m).unwrap();
    let cost = CostSpec {
        bounds: Bounds::CorridorInTime {
            corridor: &corridor,
            frame_speed: 14.0,
        },
        y_target: 3.5,
        v_target: 14.0,
        weight_speed: cfg.mpc.weight_speed,
        road_curvature: 0.0,
        lateral_accel_prev: Some(0.0),
        floor: &[],
    };
    let guess = vec![Input::default(); cfg.mpc.hc];
    c.bench_function("parts/assemble", |b| {
        b.iter(|| black_box(mpc::assemble(&cfg, &cost, black_box(&sc.ego), &guess)))
    });
    let (qp, _, _) = mpc::assemble(&cfg, &cost, &sc.ego, &guess);
    c.bench_function("parts/solve_qp", |b| {
        b.iter(|| black_box(mpc::solve_qp(&cfg, black_box(&qp))))
    });
}

criterion_group!(benches, bench, bench_parts);
criterion_main!(benches);
