//! The allowlist for users' route files.
//!
//! Built from SUMO 1.28's `data/xsd/types/route.xsd`, keeping what a motorway scenario uses:
//! vehicle types (with the Krauss, IDM, EIDM, W99, Wiedemann and ACC car-following
//! parameters and the LC2013/SL2015 lane-change parameters), routes and route
//! distributions, vehicles, flows and trips, stops on lanes or edges, and generic params.
//! Left out on purpose: persons, containers and their plans (not part of a lcsim scenario),
//! `<include>` (reads another file), stops at infrastructure from additional files
//! (`busStop`, `parkingArea`, ...), `reroute` and `hasDriverState` (they equip devices), and
//! `imgFile` / `osgFile` (files).

use super::check::{Element, FileKind, Schema, ValueForm};

/// Joins two string arrays at compile time.
macro_rules! concat_arrays {
    ($a:expr, $b:expr) => {{
        const A: &[&str] = &$a;
        const B: &[&str] = &$b;
        const N: usize = A.len() + B.len();
        let mut out: [&str; N] = [""; N];
        let mut i = 0;
        while i < A.len() {
            out[i] = A[i];
            i += 1;
        }
        while i < N {
            out[i] = B[i - A.len()];
            i += 1;
        }
        out
    }};
}

/// What vehicles, flows and trips share: type and route, departure and arrival, looks.
macro_rules! depart_arrive {
    () => {
        [
            "type",
            "color",
            "depart",
            "departLane",
            "departPos",
            "departSpeed",
            "departPosLat",
            "departEdge",
            "arrivalLane",
            "arrivalPos",
            "arrivalSpeed",
            "arrivalPosLat",
            "arrivalEdge",
            "speedFactor",
            "insertionChecks",
            "via",
        ]
    };
}

pub(super) const VEHICLE_ATTRS: &[&str] = &concat_arrays!(["id", "route"], depart_arrive!());

pub(super) const FLOW_ATTRS: &[&str] = &concat_arrays!(
    [
        "id",
        "route",
        "from",
        "to",
        "begin",
        "end",
        "period",
        "vehsPerHour",
        "perHour",
        "probability",
        "number",
    ],
    depart_arrive!()
);

pub(super) const TRIP_ATTRS: &[&str] = &concat_arrays!(["id", "from", "to"], depart_arrive!());

pub(super) const VTYPE_ATTRS: &[&str] = &[
    // Identity, size, class and looks.
    "id",
    "length",
    "width",
    "height",
    "mass",
    "minGap",
    "minGapLat",
    "maxSpeed",
    "desiredMaxSpeed",
    "maxSpeedLat",
    "latAlignment",
    "speedFactor",
    "speedDev",
    "probability",
    "vClass",
    "emissionClass",
    "guiShape",
    "color",
    "actionStepLength",
    // Car-following: common, Krauss, IDM, EIDM, W99, Wiedemann, ACC.
    "carFollowModel",
    "accel",
    "decel",
    "emergencyDecel",
    "apparentDecel",
    "sigma",
    "sigmaStep",
    "tau",
    "startupDelay",
    "collisionMinGapFactor",
    "delta",
    "stepping",
    "adaptTime",
    "adaptFactor",
    "tPersDrive",
    "tpreview",
    "treaction",
    "tPersEstimate",
    "ccoolness",
    "sigmaleader",
    "sigmagap",
    "sigmaerror",
    "jerkmax",
    "epsilonacc",
    "taccmax",
    "Mflatness",
    "Mbegin",
    "vehdynamics",
    "maxvehpreview",
    "cc1",
    "cc2",
    "cc3",
    "cc4",
    "cc5",
    "cc6",
    "cc7",
    "cc8",
    "cc9",
    "security",
    "estimation",
    "speedControlGain",
    "speedControlMinGap",
    "gapClosingControlGainSpeed",
    "gapClosingControlGainSpace",
    "gapControlGainSpeed",
    "gapControlGainSpace",
    "collisionAvoidanceGainSpeed",
    "collisionAvoidanceGainSpace",
    "collisionAvoidanceOverride",
    // Lane changing (LC2013, SL2015).
    "laneChangeModel",
    "lcStrategic",
    "lcCooperative",
    "lcSpeedGain",
    "lcKeepRight",
    "lcSublane",
    "lcOpposite",
    "lcPushy",
    "lcPushyGap",
    "lcAssertive",
    "lcImpatience",
    "lcTimeToImpatience",
    "lcAccelLat",
    "lcLookaheadLeft",
    "lcSpeedGainRight",
    "lcSpeedGainLookahead",
    "lcSpeedGainRemainTime",
    "lcSpeedGainUrgency",
    "lcStrategicLookahead",
    "lcCooperativeSpeed",
    "lcCooperativeRoundabout",
    "lcOvertakeRight",
    "lcOvertakeDeltaSpeedFactor",
    "lcKeepRightAcceptanceTime",
    "lcSigma",
    "lcLaneDiscipline",
    "lcMaxSpeedLatStanding",
    "lcMaxSpeedLatFactor",
    "lcMaxDistLatStanding",
    "lcTurnAlignmentDistance",
    "lcContRight",
    // Junctions and teleporting.
    "impatience",
    "jmCrossingGap",
    "jmDriveAfterYellowTime",
    "jmDriveAfterRedTime",
    "jmDriveRedSpeed",
    "jmIgnoreKeepClearTime",
    "jmIgnoreFoeSpeed",
    "jmIgnoreFoeProb",
    "jmIgnoreJunctionFoeProb",
    "jmSigmaMinor",
    "jmStoplineGap",
    "jmStoplineGapMinor",
    "jmTimegapMinor",
    "jmExtraGap",
    "jmAdvance",
    "timeToTeleport",
    "speedFactorPremature",
];

pub(super) const ROUTE_ATTRS: &[&str] =
    &["id", "edges", "color", "probability", "repeat", "cycleTime"];

pub(super) const STOP_ATTRS: &[&str] = &[
    "lane",
    "edge",
    "startPos",
    "endPos",
    "posLat",
    "friendlyPos",
    "duration",
    "until",
    "arrival",
    "extension",
    "parking",
    "speed",
    "index",
];

/// The demand elements of a route file, with `$root` as the file's root element: route files
/// (`<routes>`) and additional files (`<additional>`) accept the same vehicle types, routes,
/// vehicles, flows and trips. `$param_parent`s are further elements (of the file kind using
/// the macro) that may carry `<param>`s; `$extra` are that kind's own elements.
macro_rules! demand_elements {
    ($root:literal, [$($param_parent:literal),* $(,)?], [$($extra:expr),* $(,)?] $(,)?) => {
        [
            Element {
                name: $root,
                parents: &[],
                attrs: &[],
            },
            Element {
                name: "vType",
                parents: &[$root, "vTypeDistribution"],
                attrs: super::routes::VTYPE_ATTRS,
            },
            Element {
                name: "vTypeDistribution",
                parents: &[$root],
                attrs: &["id", "vTypes", "probabilities", "deterministic"],
            },
            Element {
                name: "route",
                parents: &[$root, "vehicle", "flow", "routeDistribution"],
                attrs: super::routes::ROUTE_ATTRS,
            },
            Element {
                name: "routeDistribution",
                parents: &[$root, "vehicle", "flow"],
                attrs: &["id", "routes", "probabilities", "last"],
            },
            Element {
                name: "vehicle",
                parents: &[$root],
                attrs: super::routes::VEHICLE_ATTRS,
            },
            Element {
                name: "flow",
                parents: &[$root, "interval"],
                attrs: super::routes::FLOW_ATTRS,
            },
            Element {
                name: "trip",
                parents: &[$root],
                attrs: super::routes::TRIP_ATTRS,
            },
            Element {
                name: "interval",
                parents: &[$root],
                attrs: &["begin", "end"],
            },
            Element {
                name: "stop",
                parents: &["vehicle", "flow", "trip", "route"],
                attrs: super::routes::STOP_ATTRS,
            },
            Element {
                name: "param",
                parents: &["vType", "vehicle", "flow", "trip", "route" $(, $param_parent)*],
                attrs: &["key", "value"],
            },
            $($extra,)*
        ]
    };
}
pub(super) use demand_elements;

const ELEMENTS: &[Element] = &demand_elements!("routes", [], []);

pub(super) const PEOPLE: &str =
    "persons and containers are not part of a lcsim scenario (it simulates \
                      vehicles on a motorway); remove it";

/// Why `<include>` is refused, in every file kind.
pub(super) const INCLUDE: &str =
    "<include> makes SUMO read another file; put its content into this file instead";

const REFUSED: &[(&str, &str)] = &[
    ("include", INCLUDE),
    ("person", PEOPLE),
    ("personFlow", PEOPLE),
    ("container", PEOPLE),
    ("containerFlow", PEOPLE),
];

/// `HBEFA3/PC_G_EU4`, `PHEMlight/PC_G_EU4`, `Energy/unknown`, `Zero`: a model name and a
/// class name from SUMO's built-in tables, never a path.
pub(super) fn is_emission_class(v: &str) -> bool {
    let ok = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            && !s.contains("..")
    };
    match v.split_once('/') {
        Some((model, class)) => ok(model) && ok(class),
        None => ok(v),
    }
}

pub(crate) const ROUTES: Schema = Schema {
    kind: FileKind::Routes,
    root: "routes",
    elements: ELEMENTS,
    refused: REFUSED,
    free_text: &[],
    value_forms: &[ValueForm {
        attr: "emissionClass",
        accepts: is_emission_class,
        expected: "an emission class such as HBEFA3/PC_G_EU4",
    }],
};
