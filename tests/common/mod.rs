#![cfg(feature = "sumo")]
//! Shared set-up of the SUMO tests: real worker processes (this crate's `lcsim` binary)
//! running the venv's libsumo, found relative to CARGO_MANIFEST_DIR.
#![allow(dead_code)]

use lcsim::params::Params;
use lcsim::record::TraceStep;
use lcsim::sumo::{Pool, PoolConfig};
use lcsim::world::{DriverSpec, RunSpec, Scenario};
use std::path::{Path, PathBuf};

pub fn manifest_dir() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn venv_python() -> PathBuf {
    manifest_dir().join(".venv/bin/python")
}

pub fn pool(size: usize) -> Pool {
    let mut cfg = PoolConfig::new(env!("CARGO_BIN_EXE_lcsim"), size);
    cfg.python = Some(venv_python());
    Pool::new(cfg)
}

pub fn spec(scenario: Scenario, driver: DriverSpec, duration_s: f64) -> RunSpec {
    RunSpec {
        scenario,
        driver,
        seed: 1,
        duration_s,
        params: Params::default(),
    }
}

/// The bumper-to-bumper gap along x from the ego to vehicle `id` at this step, computed
/// from the recorded rectangles (independently of the pilot's own neighbour search).
pub fn gap_to(step: &TraceStep, id: &str) -> f64 {
    let other = step.others.iter().find(|o| o.id == id).unwrap();
    step.ego.footprint().longitudinal_gap(&other.footprint())
}
