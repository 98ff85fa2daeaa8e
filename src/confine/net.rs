//! The allowlist for users' networks.
//!
//! Built from SUMO 1.28's `data/xsd/net_file.xsd` and checked against what netconvert and
//! netgenerate 1.28 actually write (straight motorways, on-ramps, traffic-light and
//! priority crossings, roundabouts, sidewalks and crossings, typed edges, geo-referenced
//! nets). A network is only read by SUMO, so the risk is small; refused are the parts
//! that reference other things or write: `<include>`, traffic-light `<param>`s (an actuated
//! light's `file` param names its detectors' output), and the programmable traffic-light
//! logic (`condition`, `assignment`, `function`) and TAZ that a motorway scenario does not
//! need.

use super::check::{Element, FileKind, Schema};

const ELEMENTS: &[Element] = &[
    Element {
        name: "net",
        parents: &[],
        attrs: &[
            "version",
            "junctionCornerDetail",
            "junctionLinkDetail",
            "lefthand",
            "rectangularLaneCut",
            "walkingareas",
            "limitTurnSpeed",
            "checkLaneFoesAll",
            "checkLaneFoesRoundabout",
            "tlsIgnoreInternalJunctionJam",
            "spreadType",
            "avoidOverlap",
            "junctionHigherSpeed",
            "internalJunctionsVehicleWidth",
            "junctionsMinimalShape",
            "junctionsEndpointShape",
        ],
    },
    Element {
        name: "location",
        parents: &["net"],
        attrs: &["netOffset", "convBoundary", "origBoundary", "projParameter"],
    },
    Element {
        name: "type",
        parents: &["net"],
        attrs: &[
            "id",
            "priority",
            "numLanes",
            "speed",
            "friction",
            "allow",
            "disallow",
            "discard",
            "oneway",
            "width",
            "widthResolution",
            "maxWidth",
            "minWidth",
            "sidewalkWidth",
            "bikeLaneWidth",
            "spreadType",
        ],
    },
    Element {
        name: "restriction",
        parents: &["type"],
        attrs: &["vClass", "speed"],
    },
    Element {
        name: "edge",
        parents: &["net"],
        attrs: &[
            "id",
            "function",
            "from",
            "to",
            "name",
            "priority",
            "length",
            "bidi",
            "type",
            "routingType",
            "shape",
            "distance",
            "spreadType",
            "crossingEdges",
        ],
    },
    Element {
        name: "lane",
        parents: &["edge"],
        attrs: &[
            "id",
            "index",
            "allow",
            "disallow",
            "prefer",
            "speed",
            "friction",
            "length",
            "endOffset",
            "width",
            "acceleration",
            "shape",
            "customShape",
            "type",
            "changeRight",
            "changeLeft",
            "outlineShape",
        ],
    },
    Element {
        name: "neigh",
        parents: &["lane"],
        attrs: &["lane"],
    },
    Element {
        name: "stopOffset",
        parents: &["edge", "lane"],
        attrs: &["value", "vClasses", "exceptions"],
    },
    Element {
        name: "tlLogic",
        parents: &["net"],
        attrs: &["id", "type", "programID", "offset"],
    },
    Element {
        name: "phase",
        parents: &["tlLogic"],
        attrs: &[
            "duration",
            "state",
            "minDur",
            "maxDur",
            "earliestEnd",
            "latestEnd",
            "vehext",
            "yellow",
            "red",
            "next",
            "name",
        ],
    },
    Element {
        name: "junction",
        parents: &["net"],
        attrs: &[
            "id",
            "x",
            "y",
            "z",
            "type",
            "incLanes",
            "intLanes",
            "shape",
            "name",
            "radius",
            "customShape",
            "rightOfWay",
            "fringe",
            "roundabout",
        ],
    },
    Element {
        name: "request",
        parents: &["junction"],
        attrs: &["index", "response", "foes", "cont"],
    },
    Element {
        name: "connection",
        parents: &["net"],
        attrs: &[
            "from",
            "to",
            "fromLane",
            "toLane",
            "pass",
            "keepClear",
            "contPos",
            "visibility",
            "allow",
            "disallow",
            "speed",
            "length",
            "shape",
            "uncontrolled",
            "via",
            "tl",
            "linkIndex",
            "linkIndex2",
            "changeRight",
            "changeLeft",
            "indirect",
            "type",
            "dir",
            "state",
        ],
    },
    Element {
        name: "prohibition",
        parents: &["net"],
        attrs: &["prohibitor", "prohibited"],
    },
    Element {
        name: "roundabout",
        parents: &["net"],
        attrs: &["nodes", "edges"],
    },
    Element {
        name: "param",
        parents: &["edge", "lane", "junction", "connection"],
        attrs: &["key", "value"],
    },
];

const REFUSED: &[(&str, &str)] = &[
    (
        "include",
        "<include> makes SUMO read another file; put its content into this file instead",
    ),
    (
        "taz",
        "traffic assignment zones are not part of a lcsim scenario; remove the <taz>",
    ),
    (
        "condition",
        "programmable traffic-light logic is not accepted; use netconvert's static or \
         actuated programs",
    ),
    (
        "assignment",
        "programmable traffic-light logic is not accepted; use netconvert's static or \
         actuated programs",
    ),
    (
        "function",
        "programmable traffic-light logic is not accepted; use netconvert's static or \
         actuated programs",
    ),
];

pub(crate) const NET: Schema = Schema {
    kind: FileKind::Net,
    root: "net",
    elements: ELEMENTS,
    refused: REFUSED,
    // Street and junction names are only displayed; "A1/A2" is a name, not a path.
    free_text: &["name"],
    value_forms: &[],
};
