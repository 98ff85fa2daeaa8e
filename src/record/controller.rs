//! [`ControllerChoice`]: who drives the ego, the one name for it everywhere (a request's
//! `controller`, `--controller`, `result.json`, a seed report's columns, a baseline), each
//! written as its serde name (`cdt-apf-mpc`, `apf-mpc`, `sumo`, `sumo-sl2015`).

use clap::ValueEnum;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Who drives the ego.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, ValueEnum, ToSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerChoice {
    /// The paper's decision making and CDT-APF-MPC.
    #[default]
    CdtApfMpc,
    /// The paper's decision making and the APF-MPC baseline.
    ApfMpc,
    /// SUMO's own car-following and LC2013 lane changing (SUMO world only).
    Sumo,
    /// SUMO's own car-following and its sublane model SL2015, the whole simulation on
    /// sublanes (`cosim.sublane_resolution`; SUMO world only).
    SumoSl2015,
}

impl ControllerChoice {
    /// Its serde name (`cdt-apf-mpc`, `apf-mpc`, `sumo`, `sumo-sl2015`).
    pub fn name(self) -> &'static str {
        match self {
            ControllerChoice::CdtApfMpc => "cdt-apf-mpc",
            ControllerChoice::ApfMpc => "apf-mpc",
            ControllerChoice::Sumo => "sumo",
            ControllerChoice::SumoSl2015 => "sumo-sl2015",
        }
    }

    /// Whether SUMO's own model drives the ego (not lcsim's decision and controller).
    pub fn is_sumo(self) -> bool {
        matches!(self, ControllerChoice::Sumo | ControllerChoice::SumoSl2015)
    }
}

impl std::fmt::Display for ControllerChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_name_is_the_serde_name_and_the_flag() {
        for c in ControllerChoice::value_variants() {
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
            assert_eq!(ControllerChoice::from_str(c.name(), false), Ok(*c));
        }
    }
}
