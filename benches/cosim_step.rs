//! Co-simulation overhead per step and the wall time of a whole run.
//!
//! `cargo bench --bench cosim_step` measures, on paper-medium with the lane-keeping driver:
//! 1. SUMO's bare `simulationStep()` (timed inside Python, so no bridge in it);
//! 2. one full bridge step from Rust in this process: the ego command (moveToXY + setSpeed),
//!    the step, every vehicle's state read back and converted to Rust structs;
//! 3. a whole 20 s paper-medium run (400 steps) through the pool, after the worker is up:
//!    the request, the loop in the worker (driver, sync check, record) and the trace back,
//!    with the lane-keeping driver, SUMO's own model and the paper's pilot (whose per-step
//!    compute time is printed too).
//!
//! Under `cargo test --all-targets` (no `--bench` argument) it runs a few steps as a smoke test.

use lcsim::motion::ControllerKind;
use lcsim::params::{PaperCase, Params};
use lcsim::sumo::bridge::Bridge;
use lcsim::sumo::frames::{centre_to_sumo, CentrePose};
use lcsim::sumo::scenario::prepare;
use lcsim::sumo::sim::SumoCommand;
use lcsim::sumo::{Pool, PoolConfig};
use lcsim::world::{DriverSpec, RunSpec, Scenario};
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn spec(driver: DriverSpec, duration_s: f64) -> RunSpec {
    RunSpec {
        scenario: Scenario::paper(PaperCase::Medium),
        driver,
        seed: 1,
        duration_s,
        params: Params::default(),
        fleet: Vec::new(),
        penetration: 0.0,
        fleet_aggressiveness: None,
        threads: 0,
        fleet_summaries_only: false,
        fcd_export: Default::default(),
    }
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let (steps, reps, runs) = if full { (400, 10, 20) } else { (5, 1, 1) };
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::env::set_var(
        lcsim::sumo::python::PYTHON_ENV,
        manifest.join(".venv/bin/python"),
    );
    let dir = tempfile::tempdir().expect("temp dir");

    // 1 + 2: in this process, with SUMO's FCD output on (the default) and off.
    let mut bridge = Bridge::load().expect("bridge");
    for fcd in [true, false] {
        let mut s = spec(DriverSpec::LaneKeeping { speed: None }, 20.0);
        s.params.cosim.fcd_output = fcd;
        let job = prepare(&s, &dir.path().join(format!("inproc-{fcd}"))).expect("prepare");
        let mut bare = Vec::new();
        let mut bridged = Vec::new();
        for _ in 0..reps {
            let (state, _) = bridge.start(&job.sim).expect("start");
            let ego = state
                .vehicles
                .iter()
                .find(|v| v.id == "ego")
                .expect("ego")
                .clone();
            let mut x = 0.0;
            for _ in 0..steps {
                x += 13.0 * 0.05;
                let pose = centre_to_sumo(
                    CentrePose {
                        x,
                        y: 0.0,
                        psi: 0.0,
                    },
                    ego.length,
                );
                let t0 = Instant::now();
                let s = bridge
                    .step(Some(SumoCommand { pose, speed: 13.0 }), &[])
                    .expect("step");
                bridged.push(t0.elapsed().as_secs_f64());
                std::hint::black_box(s);
            }
            bridge.close();
            // the bare step, on the same scenario (the ego now left to SUMO)
            bridge.start(&job.sim).expect("start");
            bare.push(bridge.bare_step_timing(steps).expect("bare"));
            bridge.close();
        }
        let bare = median(bare);
        let bridged = median(bridged);
        let label = if fcd { "FCD on " } else { "FCD off" };
        println!(
            "[{label}] bare SUMO step (4 vehicles, 0.05 s):          {:8.1} us",
            bare * 1e6
        );
        println!(
            "[{label}] bridge step (command + step + read + convert): {:8.1} us",
            bridged * 1e6
        );
        println!(
            "[{label}] bridge step / bare step:                       {:8.2} x (overhead {:.1} us)",
            bridged / bare,
            (bridged - bare) * 1e6
        );
    }

    // 3: whole runs through a worker that is already up.
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), 1);
    cfg.python = Some(manifest.join(".venv/bin/python"));
    let pool = Pool::new(cfg);
    let t0 = Instant::now();
    pool.warm_up(1).expect("worker");
    println!(
        "worker start (spawn + Python + libsumo):       {:8.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    for (name, driver) in [
        ("lane keeping", DriverSpec::LaneKeeping { speed: None }),
        ("sumo", DriverSpec::Sumo),
        (
            "pilot",
            DriverSpec::Pilot {
                controller: ControllerKind::CdtApfMpc,
                fixed_rho: None,
                lane_rule: Default::default(),
            },
        ),
    ] {
        let mut wall = Vec::new();
        let mut inner = Vec::new();
        let mut step_us = Vec::new();
        for k in 0..runs {
            let s = spec(driver.clone(), if full { 20.0 } else { 0.25 });
            let t0 = Instant::now();
            let r = pool
                .run(&s, &dir.path().join(format!("{name}{k}")))
                .expect("run");
            wall.push(t0.elapsed().as_secs_f64());
            inner.push(r.wall_time_s);
            step_us.extend(r.outcome.trace.iter().map(|s| s.step_time_us));
        }
        println!(
            "20 s paper-medium run, {name:12} driver:      {:8.1} ms (loop in the worker {:.1} ms)",
            median(wall) * 1e3,
            median(inner) * 1e3
        );
        if name == "pilot" {
            let mut sorted = step_us;
            sorted.sort_by(f64::total_cmp);
            println!(
                "pilot step_time_us over {} steps: p50 {:.1}, p99 {:.1}",
                sorted.len(),
                sorted[sorted.len() / 2],
                sorted[sorted.len() * 99 / 100]
            );
        }
    }
}
