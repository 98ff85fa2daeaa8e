//! `lcsim compare`: the same scenario under several controllers (Fig. 10), each run as
//! `lcsim run` runs it ([`super::run::execute_run`]), summarised by `record::Summary`, and
//! written as one table: `compare.json` and `compare.md` (the Markdown the README quotes).

use super::common::CliError;
use super::run::{execute_run, flag_of};
use lcsim::pilot::LaneRule;
use lcsim::record::Summary;
use lcsim::run::{
    read_params_file, AggressivenessChoice, ControllerChoice, RunRequest, WorldKind,
    DEFAULT_DURATION_S,
};
use serde::Serialize;
use serde_json::Value;
use std::path::PathBuf;

/// `lcsim compare`'s flags: a run request without its controller, the controllers, and
/// where the table goes.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// A built-in scenario (as `lcsim run --scenario`).
    #[arg(long)]
    pub scenario: String,
    /// The controllers to compare, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "cdt-apf-mpc,apf-mpc"
    )]
    pub controllers: Vec<ControllerChoice>,
    /// Where the runs happen.
    #[arg(long, value_enum, default_value_t)]
    pub world: WorldKind,
    /// `auto` (the fuzzy estimate) or a fixed rho_e in [0, 1].
    #[arg(long, alias = "rho", default_value_t, allow_negative_numbers = true)]
    pub aggressiveness: AggressivenessChoice,
    /// The lane rule (as `lcsim run --lane-rule`).
    #[arg(long, value_enum, default_value_t)]
    pub lane_rule: LaneRule,
    /// SUMO's random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulated seconds per run.
    #[arg(long = "duration", default_value_t = DEFAULT_DURATION_S)]
    pub duration_s: f64,
    /// A partial TOML parameter file over the defaults, for every run.
    #[arg(long, value_name = "FILE", value_parser = read_params_file)]
    pub params: Option<Value>,
    /// Write compare.json, compare.md and each run's result.json (in a directory named
    /// after its controller) here.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// One row of the Fig. 10 table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The controller.
    pub controller: ControllerChoice,
    /// When the ego's centre crossed the lane line (s).
    pub lane_line_s: Option<f64>,
    /// When the decision core saw the ego settled in the target lane (s).
    pub settled_s: Option<f64>,
    /// Peak |yaw rate| (rad/s).
    pub peak_yaw_rate: f64,
    /// Peak |yaw acceleration| (rad/s^2).
    pub peak_yaw_accel: f64,
    /// Peak |lateral acceleration| (m/s^2).
    pub peak_lat_accel: f64,
    /// Peak |lateral jerk| (m/s^3).
    pub peak_lat_jerk: f64,
    /// Smallest bumper-to-bumper gap (m).
    pub min_gap_m: Option<f64>,
    /// Smallest time to collision (s).
    pub min_ttc_s: Option<f64>,
    /// Collision onsets.
    pub collisions: usize,
    /// The run's whole summary.
    pub summary: Summary,
}

impl Row {
    fn of(controller: ControllerChoice, s: Summary) -> Self {
        Row {
            controller,
            lane_line_s: s.t_lane_departure,
            settled_s: s.t_lane_change_done,
            peak_yaw_rate: s.max_abs_yaw_rate,
            peak_yaw_accel: s.max_abs_yaw_accel,
            peak_lat_accel: s.max_abs_lat_accel,
            peak_lat_jerk: s.max_abs_lat_jerk,
            min_gap_m: s.min_gap_m,
            min_ttc_s: s.min_ttc_s,
            collisions: s.collisions,
            summary: s,
        }
    }
}

/// The table, as `compare.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// The scenario's name.
    pub scenario: String,
    /// `kinematic` or `sumo`.
    pub world: &'static str,
    /// The parameter overrides every run used (`null`: the defaults).
    pub params: Option<Value>,
    /// One row per controller, in the order asked for.
    pub rows: Vec<Row>,
}

impl Comparison {
    /// The Markdown table (and, for each controller after the first, how much sooner or
    /// later it settled than the first).
    pub fn markdown(&self) -> String {
        let t =
            |v: Option<f64>, unit: &str| v.map_or("-".to_string(), |v| format!("{v:.2} {unit}"));
        let mut out = String::from(
            "| controller | lane line crossed | settled | peak yaw rate | peak yaw acceleration \
             | peak lateral acceleration | peak lateral jerk | min gap | min TTC | collisions |\n\
             | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        );
        for r in &self.rows {
            out.push_str(&format!(
                "| {} | {} | {} | {:.3} rad/s | {:.3} rad/s^2 | {:.2} m/s^2 | {:.1} m/s^3 | {} | {} | {} |\n",
                r.controller,
                t(r.lane_line_s, "s"),
                t(r.settled_s, "s"),
                r.peak_yaw_rate,
                r.peak_yaw_accel,
                r.peak_lat_accel,
                r.peak_lat_jerk,
                t(r.min_gap_m, "m"),
                t(r.min_ttc_s, "s"),
                r.collisions
            ));
        }
        if let Some(base) = self.rows.last().filter(|_| self.rows.len() > 1) {
            for r in &self.rows[..self.rows.len() - 1] {
                // Manoeuvre time: from the decision to settling.
                let span = |r: &Row| Some(r.settled_s? - r.summary.t_decision?);
                if let (Some(a), Some(b)) = (span(r), span(base)) {
                    out.push_str(&format!(
                        "\n{} settles {:.2} s after its decision, {} {:.2} s: {:.1} % {}.\n",
                        r.controller,
                        a,
                        base.controller,
                        b,
                        100.0 * (b - a).abs() / b,
                        if a <= b { "sooner" } else { "later" }
                    ));
                }
            }
        }
        out
    }
}

pub fn run(args: CompareArgs) -> Result<(), CliError> {
    std::fs::create_dir_all(&args.out)
        .map_err(|e| CliError::Usage(format!("cannot create --out {}: {e}", args.out.display())))?;
    let mut rows = Vec::new();
    for &controller in &args.controllers {
        let request = RunRequest {
            scenario: Some(args.scenario.clone()),
            world: args.world,
            controller,
            aggressiveness: args.aggressiveness,
            lane_rule: args.lane_rule,
            seed: args.seed,
            duration_s: args.duration_s,
            params: args.params.clone(),
            ..RunRequest::default()
        };
        let run = request
            .validate()
            .map_err(|e| CliError::Usage(format!("--{}: {}", flag_of(&e.field), e.message)))?;
        let dir = args.out.join(controller.name());
        let outcome = execute_run(&run, Some(&dir), false)?;
        rows.push(Row::of(controller, outcome.result.summary));
    }
    let table = Comparison {
        scenario: args.scenario.clone(),
        world: args.world.name(),
        params: args.params.clone(),
        rows,
    };
    let write = |name: &str, bytes: Vec<u8>| {
        let path = args.out.join(name);
        std::fs::write(&path, bytes)
            .map_err(|e| CliError::Usage(format!("cannot write {}: {e}", path.display())))
    };
    let json = serde_json::to_vec_pretty(&table).map_err(|e| CliError::Internal(e.to_string()))?;
    write("compare.json", json)?;
    let md = table.markdown();
    write("compare.md", md.clone().into_bytes())?;
    print!("{md}");
    Ok(())
}
