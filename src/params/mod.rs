//! The one place where every model parameter lives.
//!
//! Each section is declared with [`param_section!`], which gives every field its default,
//! its unit and its source (or the reason it was chosen). From that single declaration we
//! derive the serde (de)serialisation, the compiled-in defaults, the shipped
//! `params/default.toml` and the table in `docs/parameters.md`; tests check that both
//! files are exactly what the code generates, so none of them can drift.
//!
//! Every field's range (`range = ...`) is declared with it, too: `Params::validate` checks
//! it and the server's OpenAPI document states it. Where a bound has no reason in the
//! field's source, it is a generous cap, far beyond any meaningful value, that keeps the
//! arithmetic finite (e.g. `dpf.a` <= 10 s/m keeps the von Mises term exp(a dv) far from
//! f64's overflow at the largest speed difference, 50 m/s); the checks across fields
//! (an MPC horizon within 10 s, increasing breakpoints, ...) follow in `validate`.
//!
//! A run overrides any subset of the parameters with a partial TOML document (or JSON
//! object); unknown keys and wrongly typed values are rejected with the offending key.

mod additions;
mod cosim;
mod macros;
mod motion;
mod range;
mod recordings;
mod scenario;
mod sections;

pub use additions::*;
pub use cosim::*;
pub use motion::*;
pub use range::{kind_of, ParamKind, ParamRange, RangedValue};
pub use recordings::*;
pub use scenario::*;
pub use sections::*;

use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One parameter's metadata, for documentation and for the run record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamInfo {
    /// Dotted key as written in TOML, e.g. `dpf.sigma_x`.
    pub key: String,
    /// Default value, rendered as TOML.
    pub default: String,
    /// SI unit, `1` for dimensionless.
    pub unit: &'static str,
    /// What the parameter means.
    pub meaning: String,
    /// Where the value comes from, or why it was chosen.
    pub source: &'static str,
    /// The values it may take (every element's, for an array).
    #[serde(skip)]
    pub range: ParamRange,
    /// Its JSON type.
    #[serde(skip)]
    pub kind: ParamKind,
}

impl ParamInfo {
    /// The range as the docs show it: `true or false` for a flag, `[0, 1]` (each element's,
    /// for an array) otherwise.
    pub fn range_text(&self) -> String {
        match self.kind {
            ParamKind::Boolean => "true or false".into(),
            ParamKind::Numbers(n) => format!("{n} x {}", self.range),
            ParamKind::Number | ParamKind::Integer => self.range.to_string(),
        }
    }
}

/// The complete parameter set of a run.
///
/// Every section uses `#[serde(default, deny_unknown_fields)]`: a partial document fills
/// the rest from the defaults, and a misspelt key is an error rather than silently ignored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Dynamic potential field, Eq. (1) and (3).
    pub dpf: DpfParams,
    /// Fuzzy estimation of rho_e (Section III-B, Table I).
    pub aggressiveness: AggressivenessParams,
    /// Points S, B, C: Eq. (2), (4), (5).
    pub thresholds: ThresholdParams,
    /// Lead/lag gap acceptance, Eq. (6)-(9).
    pub gap_acceptance: GapAcceptanceParams,
    /// How the decision maker is stepped in time.
    pub decision: DecisionParams,
    /// Incentive, politeness and abort of a lane change (lcsim's additions).
    pub lane_change: LaneChangeParams,
    /// The ego vehicle and its bicycle model, Eq. (11).
    pub vehicle: VehicleParams,
    /// The MPC of Eq. (12)-(13).
    pub mpc: MpcParams,
    /// The CDT safe corridor (Section IV-A).
    pub corridor: CorridorParams,
    /// Repulsive field, Eq. (10), and the baseline's attractive field.
    pub field: FieldParams,
    /// Comfort limits on the MPC's plan (lcsim's addition).
    pub comfort: ComfortParams,
    /// Simulation loop and SUMO co-simulation settings.
    pub cosim: CosimParams,
    /// The test scenarios of Section V-A and Table II.
    pub scenario: ScenarioParams,
    /// Recorded drivers: their decision events and the fit to them (lcsim's).
    pub recordings: RecordingParams,
}

/// Why a parameter document was refused.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// A parameter file could not be read.
    #[error("cannot read parameter file {path}: {source}")]
    Io {
        /// Path of the file.
        path: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The document is not valid TOML/JSON, or has an unknown key or a mistyped value.
    #[error("invalid parameters in {origin}: {message}")]
    Parse {
        /// Where the document came from (file path or "JSON overrides").
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// A value parsed but is out of its allowed range.
    #[error("invalid parameter {key}: {message}")]
    Invalid {
        /// Dotted key of the offending parameter.
        key: String,
        /// What is wrong with it.
        message: String,
    },
}

impl Params {
    /// Parse a (partial) TOML document over the compiled-in defaults.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ParamsError> {
        let params: Params = toml::from_str(text).map_err(|e| ParamsError::Parse {
            origin: origin.to_string(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        params.validate()?;
        Ok(params)
    }

    /// Load a (partial) TOML parameter file over the compiled-in defaults.
    pub fn from_toml_file(path: &Path) -> Result<Self, ParamsError> {
        let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parse a (partial) JSON object over the compiled-in defaults (the API's overrides).
    pub fn from_json_value(value: serde_json::Value) -> Result<Self, ParamsError> {
        let params: Params = serde_json::from_value(value).map_err(|e| ParamsError::Parse {
            origin: "JSON overrides".to_string(),
            message: e.to_string(),
        })?;
        params.validate()?;
        Ok(params)
    }

    /// Every parameter with its metadata, in declaration order.
    pub fn describe() -> Vec<ParamInfo> {
        let mut all = Vec::new();
        all.extend(DpfParams::describe("dpf"));
        all.extend(AggressivenessParams::describe("aggressiveness"));
        all.extend(ThresholdParams::describe("thresholds"));
        all.extend(GapAcceptanceParams::describe("gap_acceptance"));
        all.extend(DecisionParams::describe("decision"));
        all.extend(LaneChangeParams::describe("lane_change"));
        all.extend(VehicleParams::describe("vehicle"));
        all.extend(MpcParams::describe("mpc"));
        all.extend(CorridorParams::describe("corridor"));
        all.extend(FieldParams::describe("field"));
        all.extend(ComfortParams::describe("comfort"));
        all.extend(CosimParams::describe("cosim"));
        all.extend(ScenarioParams::describe("scenario"));
        all.extend(RecordingParams::describe("recordings"));
        all
    }

    /// Every value in its declared range, then the checks across fields.
    pub fn validate(&self) -> Result<(), ParamsError> {
        self.dpf.check_ranges("dpf")?;
        self.aggressiveness.check_ranges("aggressiveness")?;
        self.thresholds.check_ranges("thresholds")?;
        self.gap_acceptance.check_ranges("gap_acceptance")?;
        self.decision.check_ranges("decision")?;
        self.lane_change.check_ranges("lane_change")?;
        self.vehicle.check_ranges("vehicle")?;
        self.mpc.check_ranges("mpc")?;
        self.corridor.check_ranges("corridor")?;
        self.field.check_ranges("field")?;
        self.comfort.check_ranges("comfort")?;
        self.cosim.check_ranges("cosim")?;
        self.scenario.check_ranges("scenario")?;
        self.recordings.check_ranges("recordings")?;
        self.aggressiveness.check()?;
        self.mpc.check()?;
        self.corridor.check()?;
        self.cosim.check()?;
        // Cross-field: the controller plans at least one period ahead of the loop, and its
        // horizon stays within the ten seconds the decision core looks ahead.
        require(
            self.mpc.ts >= self.cosim.step_length - 1e-12,
            "mpc.ts",
            "must be at least cosim.step_length (the MPC cannot plan finer than it is called)",
        )?;
        require(
            self.mpc.ts * self.mpc.hp as f64 <= 10.0,
            "mpc.hp",
            "mpc.hp * mpc.ts (the prediction horizon) must be at most 10 s",
        )?;
        Ok(())
    }

    /// The default parameter set as a commented TOML document (`params/default.toml`).
    pub fn default_toml() -> String {
        let mut out = String::from(
            "# lcsim default parameters, generated by `lcsim params --toml` from src/params/.\n\
             # Each value carries its unit and its source; a run may override any subset of\n\
             # them with a file in this format (`--params FILE`). Unknown keys are an error.\n",
        );
        let mut section = String::new();
        for info in Self::describe() {
            let (sec, name) = info.key.split_once('.').expect("keys are section.name");
            if sec != section {
                let _ = write!(out, "\n[{sec}]\n");
                section = sec.to_string();
            }
            let _ = writeln!(
                out,
                "# {} [{}] in {}. Source: {}",
                info.meaning,
                info.unit,
                info.range_text(),
                info.source
            );
            let _ = writeln!(out, "{name} = {}", info.default);
        }
        out
    }

    /// The parameter table as Markdown (`docs/parameters.md`).
    pub fn markdown_table() -> String {
        let mut out = String::from(
            "# Parameters\n\n\
             Generated by `lcsim params --markdown` from `src/params/`; a test checks that this\n\
             file matches the code. Override any of them with `--params FILE` (TOML, see\n\
             `params/default.toml`) or the API's `params` object. A value outside its range\n\
             (declared with the parameter, stated in the API's OpenAPI document too) is refused.\n\n\
             | key | default | unit | range | meaning | source or reason |\n\
             | --- | --- | --- | --- | --- | --- |\n",
        );
        for info in Self::describe() {
            let _ = writeln!(
                out,
                "| `{}` | `{}` | {} | {} | {} | {} |",
                info.key,
                info.default.replace('|', "\\|"),
                info.unit,
                info.range_text(),
                info.meaning.replace('|', "\\|"),
                info.source.replace('|', "\\|")
            );
        }
        out
    }
}

/// Check helpers shared by the sections' `check` functions.
pub(crate) fn require(ok: bool, key: &str, message: &str) -> Result<(), ParamsError> {
    if ok {
        Ok(())
    } else {
        Err(ParamsError::Invalid {
            key: key.to_string(),
            message: message.to_string(),
        })
    }
}

pub(crate) fn require_finite(values: &[f64], key: &str) -> Result<(), ParamsError> {
    require(
        values.iter().all(|v| v.is_finite()),
        key,
        "must be finite numbers",
    )
}

pub(crate) fn require_increasing(values: &[f64], key: &str) -> Result<(), ParamsError> {
    require_finite(values, key)?;
    require(
        values.windows(2).all(|w| w[0] < w[1]),
        key,
        "breakpoints must be strictly increasing",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        Params::default().validate().unwrap();
    }

    #[test]
    fn partial_document_keeps_other_defaults() {
        let p = Params::from_toml_str("[dpf]\nsigma_x = 30.0\n", "test").unwrap();
        assert_eq!(p.dpf.sigma_x, 30.0);
        let d = Params::default();
        assert_eq!(p.dpf.a, d.dpf.a);
        assert_eq!(p.gap_acceptance, d.gap_acceptance);
    }

    #[test]
    fn unknown_key_is_rejected_with_its_name() {
        let err = Params::from_toml_str("[dpf]\nsigma_z = 1.0\n", "test").unwrap_err();
        assert!(err.to_string().contains("sigma_z"), "{err}");
        let err = Params::from_toml_str("[nonsense]\nx = 1\n", "test").unwrap_err();
        assert!(err.to_string().contains("nonsense"), "{err}");
    }

    #[test]
    fn wrong_type_is_rejected_with_its_name() {
        let err = Params::from_toml_str("[dpf]\nsigma_x = \"wide\"\n", "test").unwrap_err();
        assert!(err.to_string().contains("sigma_x"), "{err}");
    }

    #[test]
    fn out_of_range_value_is_rejected() {
        let err = Params::from_toml_str("[dpf]\nsigma_x = -1.0\n", "test").unwrap_err();
        assert!(err.to_string().contains("dpf.sigma_x"), "{err}");
    }

    #[test]
    fn default_toml_round_trips_to_the_defaults() {
        let parsed = Params::from_toml_str(&Params::default_toml(), "generated").unwrap();
        assert_eq!(parsed, Params::default());
    }

    #[test]
    fn json_overrides_work_and_reject_unknown_keys() {
        let p = Params::from_json_value(serde_json::json!({"thresholds": {"a_max": 6.0}})).unwrap();
        assert_eq!(p.thresholds.a_max, 6.0);
        assert!(Params::from_json_value(serde_json::json!({"thresholds": {"amax": 6.0}})).is_err());
    }

    #[test]
    fn every_parameter_has_unit_and_source() {
        for info in Params::describe() {
            assert!(!info.unit.is_empty(), "{} has no unit", info.key);
            assert!(info.source.len() > 8, "{} has no source", info.key);
            assert!(!info.meaning.is_empty(), "{} has no meaning", info.key);
        }
    }
}
