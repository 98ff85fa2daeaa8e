//! `lcsim estimate`: rho_e, its level and the thresholds of one initial situation.

use super::common::{check_quantity, print_json, CliError, ParamsOpt};
use lcsim::decision::estimate_case;

#[derive(Debug, clap::Args)]
pub struct EstimateArgs {
    /// The ego's initial speed (m/s).
    #[arg(long, allow_negative_numbers = true)]
    pub ego_speed: f64,
    /// The preceding car's speed (m/s).
    #[arg(long, allow_negative_numbers = true)]
    pub preceding_speed: f64,
    /// Initial bumper-to-bumper gap to the preceding car (m).
    #[arg(long, allow_negative_numbers = true)]
    pub gap: f64,
    /// Use this aggressiveness instead of the fuzzy estimate (0..1).
    #[arg(long, allow_negative_numbers = true)]
    pub rho: Option<f64>,
    #[command(flatten)]
    pub params: ParamsOpt,
    /// Print JSON (keys rho_e, level, u0, d_s, d_b, d_c, u_b, u_c).
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: EstimateArgs) -> Result<(), CliError> {
    let ego = check_quantity("ego-speed", args.ego_speed, 0.0, true)?;
    let pre = check_quantity("preceding-speed", args.preceding_speed, 0.0, true)?;
    let gap = check_quantity("gap", args.gap, 0.0, false)?;
    if let Some(r) = args.rho {
        if !(0.0..=1.0).contains(&r) {
            return Err(CliError::Usage(format!(
                "--rho must lie in [0, 1], got {r}"
            )));
        }
    }
    let params = args.params.load()?;
    let e = estimate_case(&params, ego, pre, gap, args.rho);
    if args.json {
        return print_json(&e);
    }
    println!("ego {ego} m/s behind a {pre} m/s car, gap {gap} m");
    println!("  rho_e  {:.4}  ({})", e.rho_e, e.level);
    println!("  U0     {:.4}", e.u0);
    println!("  S      d_s = {:7.3} m   minimal safe gap, Eq. (2)", e.d_s);
    println!(
        "  B      d_B = {:7.3} m   U_B = {:.4}   lane-change intention, Eq. (4)",
        e.d_b, e.u_b
    );
    println!(
        "  C      d_C = {:7.3} m   U_C = {:.4}   lane keeping, Eq. (5)",
        e.d_c, e.u_c
    );
    Ok(())
}
