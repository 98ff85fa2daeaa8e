//! `lcsim calibrate --tracks DIR`: the decision's parameters fitted to recorded drivers
//! (see `lcsim::record::driver_fit`), the fit reported and the fitted set written.

use super::common::{print_json, CliError};
use super::params_cmd::{CalibrateArgs, TracksFormat};
use lcsim::record::driver_fit::{fit, fit_keys, recorded_drivers, FitReport};
use lcsim::record::highd::{read_lcsim_ids, read_recording, recordings_in, Recording};
use lcsim::record::ngsim::read_ngsim;
use lcsim::record::recorded_decisions::{decision_events, EventRule};
use std::collections::HashMap;
use std::fmt::Write as _;

/// The parameters fitted when none is named: where the intention starts (Eq. 4) and the
/// critical gaps' constants (Eq. 6), the three the decision events bound most directly.
const DEFAULT_FIT: [&str; 3] = [
    "thresholds.beta_i",
    "gap_acceptance.eta_l",
    "gap_acceptance.eta_f",
];

const ROLES: [&str; 3] = ["ego", "fleet", "traffic"];

pub fn run(args: CalibrateArgs) -> Result<(), CliError> {
    let dir = args.tracks.clone().expect("called with --tracks");
    let usage = CliError::Usage;
    let base = args.params.load()?;
    let patterns: Vec<String> = if args.fit.is_empty() {
        DEFAULT_FIT.iter().map(|k| k.to_string()).collect()
    } else {
        args.fit.clone()
    };
    let keys = fit_keys(&patterns).map_err(|e| usage(e.to_string()))?;
    if let Some(bad) = args.role.iter().find(|r| !ROLES.contains(&r.as_str())) {
        return Err(usage(format!(
            "--role {bad}: a role is one of {}",
            ROLES.join(", ")
        )));
    }
    let ngsim = args.tracks_format == TracksFormat::Ngsim;
    if ngsim && !args.role.is_empty() {
        return Err(usage(
            "--role reads NN_lcsimIds.csv of a recording `lcsim export` wrote: not for NGSIM"
                .into(),
        ));
    }
    let recordings = if ngsim {
        vec![args.recording.first().copied().unwrap_or(1)]
    } else if args.recording.is_empty() {
        recordings_in(&dir).map_err(|e| usage(e.to_string()))?
    } else {
        args.recording.clone()
    };
    if recordings.is_empty() {
        return Err(usage(format!(
            "{}: no recording (no NN_tracks.csv) in it",
            dir.display()
        )));
    }
    let read = |id: u32| -> Result<Recording, CliError> {
        let recording = if ngsim {
            read_ngsim(&dir, id)
        } else {
            read_recording(&dir, id)
        };
        recording.map_err(|e| usage(e.to_string()))
    };
    let rule = EventRule::of(&base);
    let mut drivers = Vec::new();
    for &id in &recordings {
        let recording = read(id)?;
        let roles = if args.role.is_empty() {
            None
        } else {
            Some(read_lcsim_ids(&dir, id).map_err(|e| usage(e.to_string()))?)
        };
        let mut fastest: HashMap<u32, f64> = HashMap::new();
        for r in &recording.rows {
            let v = fastest.entry(r.id).or_insert(0.0);
            *v = v.max(r.x_velocity.abs());
        }
        let events = decision_events(&recording, &rule)
            .into_iter()
            .filter(|e| {
                roles.as_ref().is_none_or(|roles| {
                    roles
                        .get(&e.vehicle)
                        .is_some_and(|(_, role)| args.role.contains(role))
                })
            })
            .collect();
        drivers.extend(recorded_drivers(id, events, |v| {
            fastest.get(&v).copied().unwrap_or(0.0)
        }));
    }
    let (fitted, report) = fit(&base, &keys, &drivers).map_err(|e| usage(e.to_string()))?;
    if let Some(path) = &args.report {
        let text =
            serde_json::to_string_pretty(&report).map_err(|e| CliError::Internal(e.to_string()))?;
        std::fs::write(path, text)
            .map_err(|e| usage(format!("cannot write {}: {e}", path.display())))?;
    }
    if let Some(path) = &args.out {
        let body = toml::to_string(&fitted).map_err(|e| CliError::Internal(e.to_string()))?;
        let text = format!("{}{body}", toml_header(&report, &recordings));
        std::fs::write(path, text)
            .map_err(|e| usage(format!("cannot write {}: {e}", path.display())))?;
    }
    if args.json {
        return print_json(&report);
    }
    print!("{}", summary(&report));
    Ok(())
}

/// The comment that opens the written parameter file: what was fitted, to what.
fn toml_header(report: &FitReport, recordings: &[u32]) -> String {
    let mut out =
        String::from("# Fitted by `lcsim calibrate --tracks` (maximum likelihood of the\n");
    let _ = writeln!(
        out,
        "# decision events of {} drivers in recordings {:?}: {} events, {} lane changes).",
        report.drivers, recordings, report.events, report.changes
    );
    for f in &report.fitted {
        let _ = writeln!(
            out,
            "#   {} = {:.4} {} (from {:.4})",
            f.key, f.value, f.unit, f.start
        );
    }
    out.push_str("# Every parameter follows: the set the fit's decisions were made with.\n");
    out
}

/// The report as a reader would have it.
pub fn summary(r: &FitReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} drivers, {} overtaking decision events, {} lane changes; {} likelihood evaluations",
        r.drivers, r.events, r.changes, r.evaluations
    );
    let _ = writeln!(out, "\n| parameter | start | fitted | bounds |");
    let _ = writeln!(out, "|---|---|---|---|");
    for f in &r.fitted {
        let unit = if f.unit == "1" {
            String::new()
        } else {
            format!(" ({})", f.unit)
        };
        let _ = writeln!(
            out,
            "| `{}`{unit} | {:.4} | {:.4} | [{}, {}] |",
            f.key, f.start, f.value, f.bounds[0], f.bounds[1]
        );
    }
    let [g, p] = r.noise_bounds;
    let _ = writeln!(
        out,
        "| decision noise tau_gap (m) / tau_p | {} / {} | {:.3} / {:.3} | [{}, {}] / [{}, {}] |",
        r.noise_start.gap_m,
        r.noise_start.logit,
        r.noise.gap_m,
        r.noise.logit,
        g[0],
        g[1],
        p[0],
        p[1]
    );
    let auc = |a: Option<f64>| a.map_or("-".to_string(), |a| format!("{a:.3}"));
    let _ = writeln!(
        out,
        "\n| parameters | log-likelihood | ROC AUC of P(start) / of the intention | agreement | changes decided | recorded changes reproduced |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    let _ = writeln!(
        out,
        "| a constant rate | {:.1} | 0.5 / 0.5 | - | - | - |",
        r.null_log_likelihood
    );
    for (name, q) in [("start", &r.at_start), ("fitted", &r.at_fit)] {
        let _ = writeln!(
            out,
            "| {name} | {:.1} | {} / {} | {:.1} % | {} | {} of {} |",
            q.log_likelihood,
            auc(q.auc),
            auc(q.auc_intention),
            100.0 * q.agreement,
            q.decided_changes,
            q.changes_reproduced,
            r.changes
        );
    }
    let _ = writeln!(
        out,
        "\nP(LC) (Eq. 7) against the observed acceptance, at the events where Eq. 7 alone decides\n(the fitted intention holds, no other check turns the gap down, no lane keeping locked):"
    );
    let _ = writeln!(out, "\n| P(LC) | events | mean P(LC) | changed |");
    let _ = writeln!(out, "|---|---|---|---|");
    for b in &r.calibration {
        let _ = writeln!(
            out,
            "| {:.1}-{:.1} | {} | {:.2} | {:.2} |",
            b.from, b.to, b.events, b.mean_p_lc, b.observed
        );
    }
    for (name, s) in [
        ("estimated (first encounter)", &r.rho_e_estimated),
        ("fitted per driver", &r.rho_e_fitted),
    ] {
        if let Some(s) = s {
            let q = s.quantiles;
            let _ = writeln!(
                out,
                "\nrho_e {name}, drivers: {}; min {:.2}, quartiles {:.2} / {:.2} / {:.2}, max {:.2}; per tenth {:?}",
                s.n, q[0], q[1], q[2], q[3], q[4], s.histogram
            );
        }
    }
    for (name, p) in [
        ("the per-driver fits", &r.population_fitted),
        ("the estimates", &r.population_estimated),
    ] {
        if let Some(p) = p {
            let _ = writeln!(
                out,
                "a fleet drawn like {name} ({} drivers): --fleet-aggressiveness beta:{:.2},{:.2}",
                p.drivers, p.alpha, p.beta
            );
        }
    }
    out
}
