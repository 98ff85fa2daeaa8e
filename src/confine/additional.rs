//! The allowlist for users' SUMO additional files (`.add.xml`).
//!
//! Built from SUMO 1.28's `data/xsd/additional_file.xsd` and its loader, keeping what a
//! motorway scenario brings in an additional file: the demand a route file may hold (SUMO
//! loads vehicle types, routes and vehicles from additional files too), induction loops and
//! lane-area detectors, edge and lane mean data, variable speed signs with their steps, and
//! static traffic-light programs. Left out on purpose: `<include>` (reads another file),
//! rerouters, calibrators, route probes, E3 detectors, vaporizers, stopping places, shapes and
//! anything else that reads a file, writes one lcsim cannot redirect, or is not part of a
//! motorway scenario.
//!
//! Detectors and mean data write their measurements to the file named by their `file`
//! attribute. That attribute is accepted with any value, since it is an output:
//! [`check_additional`] returns every occurrence with the byte range of its value, and
//! [`redirect_outputs`] rewrites them so that SUMO writes into lcsim's run directory.

use std::ops::Range;

use roxmltree::Node;

use super::check::{self, Element, FileKind, InputRejected, Schema, ValueForm};
use super::routes::{demand_elements, is_emission_class, INCLUDE, PEOPLE};

/// An attribute of an additional file that names a file SUMO writes (a detector's or an
/// edge data's `file`).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputAttr {
    /// The element (`inductionLoop`, `edgeData`, ...).
    pub element: String,
    /// Its `id`, if it has one.
    pub id: Option<String>,
    /// The value as written.
    pub value: String,
    /// Byte range of the value (inside the quotes) in the checked text.
    pub range: Range<usize>,
}

const E1_ATTRS: &[&str] = &[
    "id",
    "lane",
    "pos",
    "period",
    "freq",
    "file",
    "friendlyPos",
    "vTypes",
    "nextEdges",
    "detectPersons",
    "name",
];

const INSTANT_E1_ATTRS: &[&str] = &[
    "id",
    "lane",
    "pos",
    "file",
    "friendlyPos",
    "vTypes",
    "nextEdges",
    "detectPersons",
    "name",
];

const E2_ATTRS: &[&str] = &[
    "id",
    "lane",
    "lanes",
    "pos",
    "endPos",
    "length",
    "period",
    "freq",
    "file",
    "friendlyPos",
    "vTypes",
    "nextEdges",
    "detectPersons",
    "timeThreshold",
    "speedThreshold",
    "jamThreshold",
    "tl",
    "to",
    "show",
    "name",
];

/// `edgesFile` is listed so that it is refused with its own reason (see [`element_rules`]),
/// not as an unknown attribute.
const MEANDATA_ATTRS: &[&str] = &[
    "id",
    "period",
    "freq",
    "file",
    "begin",
    "end",
    "excludeEmpty",
    "withInternal",
    "maxTraveltime",
    "minSamples",
    "speedThreshold",
    "vTypes",
    "trackVehicles",
    "detectPersons",
    "writeAttributes",
    "edges",
    "edgesFile",
    "aggregate",
    "type",
];

/// The elements whose `file` attribute names an output.
const OUTPUT_ELEMENTS: &[&str] = &[
    "inductionLoop",
    "e1Detector",
    "instantInductionLoop",
    "laneAreaDetector",
    "e2Detector",
    "edgeData",
    "laneData",
];

/// `type` of an `<edgeData>` / `<laneData>`: which measures it writes (`hbefa` is SUMO's
/// older name for `emissions`).
const MEANDATA_TYPES: &[&str] = &["performance", "emissions", "hbefa", "harmonoise", "amitran"];

const ELEMENTS: &[Element] = &demand_elements!(
    "additional",
    ["tlLogic"],
    [
        Element {
            name: "inductionLoop",
            parents: &["additional"],
            attrs: E1_ATTRS,
        },
        Element {
            name: "e1Detector",
            parents: &["additional"],
            attrs: E1_ATTRS,
        },
        Element {
            name: "instantInductionLoop",
            parents: &["additional"],
            attrs: INSTANT_E1_ATTRS,
        },
        Element {
            name: "laneAreaDetector",
            parents: &["additional"],
            attrs: E2_ATTRS,
        },
        Element {
            name: "e2Detector",
            parents: &["additional"],
            attrs: E2_ATTRS,
        },
        Element {
            name: "edgeData",
            parents: &["additional"],
            attrs: MEANDATA_ATTRS,
        },
        Element {
            name: "laneData",
            parents: &["additional"],
            attrs: MEANDATA_ATTRS,
        },
        // `file` is listed so that it is refused with its own reason.
        Element {
            name: "variableSpeedSign",
            parents: &["additional"],
            attrs: &["id", "lanes", "pos", "name", "vTypes", "file"],
        },
        Element {
            name: "step",
            parents: &["variableSpeedSign"],
            attrs: &["time", "speed"],
        },
        // As in a network; `type` is checked by `element_rules`.
        Element {
            name: "tlLogic",
            parents: &["additional"],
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
    ]
);

const STOPPING_PLACE: &str = "stopping places (bus and train stops, parking areas, charging \
                              stations, container stops) are not part of a lcsim scenario (it \
                              simulates vehicles on a motorway); remove it";

const SHAPES: &str = "shapes and geo-locations only matter for drawing the network, and lcsim \
                      does not accept them in additional files; remove it";

const REFUSED: &[(&str, &str)] = &[
    ("include", INCLUDE),
    ("person", PEOPLE),
    ("personFlow", PEOPLE),
    ("container", PEOPLE),
    ("containerFlow", PEOPLE),
    (
        "rerouter",
        "rerouters are not supported by lcsim yet; remove the <rerouter>",
    ),
    (
        "calibrator",
        "calibrators insert and remove vehicles behind lcsim's back and write their own \
         output; remove the <calibrator> and put the demand in flows",
    ),
    (
        "routeProbe",
        "route probes only write the routes they see to a file, which lcsim does not \
         collect; remove the <routeProbe>",
    ),
    ("busStop", STOPPING_PLACE),
    ("trainStop", STOPPING_PLACE),
    ("containerStop", STOPPING_PLACE),
    ("parkingArea", STOPPING_PLACE),
    ("chargingStation", STOPPING_PLACE),
    (
        "vaporizer",
        "vaporizers remove vehicles in the middle of a run, which lcsim does not support; \
         remove the <vaporizer>",
    ),
    (
        "entryExitDetector",
        "entry-exit (E3) detectors are not supported by lcsim; use inductionLoop or \
         laneAreaDetector detectors instead",
    ),
    (
        "e3Detector",
        "entry-exit (E3) detectors are not supported by lcsim; use inductionLoop or \
         laneAreaDetector detectors instead",
    ),
    ("location", SHAPES),
    ("poi", SHAPES),
    ("poly", SHAPES),
];

pub(crate) const ADDITIONAL: Schema = Schema {
    kind: FileKind::Additional,
    root: "additional",
    elements: ELEMENTS,
    refused: REFUSED,
    // A detector's `name` is only displayed. `file` is an output (redirected, see the module
    // docs) and `edgesFile` is refused by `element_rules`, so neither is path-checked.
    free_text: &["name", "file", "edgesFile"],
    value_forms: &[ValueForm {
        attr: "emissionClass",
        accepts: is_emission_class,
        expected: "an emission class such as HBEFA3/PC_G_EU4",
    }],
};

/// Checks a user's additional file against the allowlist; returns its output attributes.
///
/// Accepted: `<additional>` with what a route file accepts (see [`super::check_routes`]),
/// `inductionLoop`/`e1Detector`, `instantInductionLoop`, `laneAreaDetector`/`e2Detector`,
/// `edgeData`, `laneData`, `variableSpeedSign` with `step`s, and static `tlLogic` programs
/// with `phase`s and `param`s. Refused: `<include>`, rerouters, calibrators, route probes, E3
/// detectors, vaporizers, stopping places, shapes, actuated traffic lights, attributes that
/// read files (`edgesFile`, a speed sign's `file`), and everything a route file refuses. The
/// element and attribute lists are checked first, then the rules of single elements; the
/// first offence is reported.
pub fn check_additional(xml: &str) -> Result<Vec<OutputAttr>, InputRejected> {
    let doc = check::parse(FileKind::Additional, xml)?;
    ADDITIONAL.check_doc(&doc)?;
    let mut outputs = Vec::new();
    for node in doc.descendants().filter(Node::is_element) {
        if let Err((attribute, reason)) = element_rules(node) {
            let pos = attribute
                .and_then(|a| node.attribute_node(a))
                .map_or(node.range().start, |a| a.range().start);
            return Err(InputRejected {
                kind: FileKind::Additional,
                line: doc.text_pos_at(pos).row,
                element: Some(node.tag_name().name().to_string()),
                attribute: attribute.map(str::to_string),
                param_key: None,
                reason,
            });
        }
        if !OUTPUT_ELEMENTS.contains(&node.tag_name().name()) {
            continue;
        }
        if let Some(file) = node.attribute_node("file") {
            outputs.push(OutputAttr {
                element: node.tag_name().name().to_string(),
                id: node.attribute("id").map(str::to_string),
                value: file.value().to_string(),
                // The raw text between the quotes, entities unexpanded, so that replacing it
                // replaces exactly what was written.
                range: file.range_value(),
            });
        }
    }
    Ok(outputs)
}

/// Rules of single elements that the element and attribute lists cannot express. Returns the
/// attribute at fault (if one is) and why.
fn element_rules(node: Node) -> Result<(), (Option<&'static str>, String)> {
    let name = node.tag_name().name();
    match name {
        "edgeData" | "laneData" => {
            if node.has_attribute("edgesFile") {
                return Err((
                    Some("edgesFile"),
                    "edgesFile makes SUMO read the edge list from another file; list the \
                     edges in the edges attribute instead"
                        .to_string(),
                ));
            }
            if let Some(ty) = node.attribute("type") {
                if !MEANDATA_TYPES.contains(&ty) {
                    return Err((
                        Some("type"),
                        format!(
                            "\"{ty}\" is not one of SUMO's mean data types ({})",
                            MEANDATA_TYPES.join(", ")
                        ),
                    ));
                }
            }
        }
        "variableSpeedSign" if node.has_attribute("file") => {
            return Err((
                Some("file"),
                "a speed sign's file makes SUMO read its steps from another file; give them \
                 as <step time=\"..\" speed=\"..\"/> children instead"
                    .to_string(),
            ));
        }
        "tlLogic" => {
            let ty = node.attribute("type").unwrap_or("static");
            if ty != "static" {
                return Err((
                    Some("type"),
                    format!(
                        "only static traffic-light programs are accepted (type \"static\"), \
                         not \"{ty}\": actuated and delay-based programs run detectors that \
                         write output files"
                    ),
                ));
            }
        }
        _ => {}
    }
    if OUTPUT_ELEMENTS.contains(&name) && node.attribute("file") == Some("") {
        return Err((
            Some("file"),
            "an empty file name makes SUMO fail to open the output; give the detector a \
             file name (lcsim writes it into the run directory)"
                .to_string(),
        ));
    }
    Ok(())
}

/// `xml` with each output attribute's value replaced by `rename(attr)`.
///
/// The replacements are XML-escaped (for either quote style); everything else is kept byte
/// for byte. `outputs` are those [`check_additional`] returned for this very `xml`.
pub fn redirect_outputs(
    xml: &str,
    outputs: &[OutputAttr],
    rename: &mut dyn FnMut(&OutputAttr) -> String,
) -> String {
    let mut order: Vec<&OutputAttr> = outputs.iter().collect();
    // From the end, so that each replacement leaves the earlier ranges where they were.
    order.sort_by_key(|o| std::cmp::Reverse(o.range.start));
    let mut out = xml.to_string();
    for attr in order {
        let value = escape_attribute(&rename(attr));
        out.replace_range(attr.range.clone(), &value);
    }
    out
}

/// Escapes a value for an XML attribute delimited by `"` or `'`.
fn escape_attribute(v: &str) -> String {
    let mut out = String::with_capacity(v.len());
    for c in v.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}
