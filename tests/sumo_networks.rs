#![cfg(feature = "sumo")]
//! The committed networks are what netconvert builds from their plain-XML sources, and SUMO
//! loads them with the geometry the scenarios assume.

mod common;

use common::{manifest_dir, python_json};
use std::process::Command;

/// The network without netconvert's leading comment (date, configuration echo).
fn body(xml: &str) -> &str {
    match (xml.find("<!--"), xml.find("-->")) {
        (Some(a), Some(b)) if a < b => xml[b + 3..].trim(),
        _ => xml.trim(),
    }
}

#[test]
fn committed_networks_are_up_to_date_with_their_sources() {
    let dir = manifest_dir().join("sumo_networks");
    let netconvert = manifest_dir().join(".venv/bin/netconvert");
    let out = tempfile::tempdir().unwrap();
    for name in ["two_lane", "three_lane", "osm_motorway"] {
        let fresh = out.path().join(format!("{name}.net.xml"));
        let status = Command::new(&netconvert)
            .arg("-c")
            .arg(dir.join(format!("{name}.netccfg")))
            .arg("--output-file")
            .arg(&fresh)
            .output()
            .unwrap();
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        let fresh = std::fs::read_to_string(&fresh).unwrap();
        let committed = std::fs::read_to_string(dir.join(format!("{name}.net.xml"))).unwrap();
        assert!(
            body(&fresh) == body(&committed),
            "sumo_networks/{name}.net.xml is stale: run `make networks`"
        );
    }
}

/// (edge, lane index, width, x0, y0, x1, y1)
type LaneRow = (String, i32, f64, f64, f64, f64, f64);

#[test]
fn networks_load_in_sumo_with_the_assumed_geometry() {
    // sumolib reads the net as SUMO does; lanes must be 3.5 m wide, straight along +x, with
    // lanes to the right of the edge line and the road from x = 0 to 2000 (netconvert defaults).
    let script = r#"
import sys, json, sumolib
out = {}
for name in sys.argv[1:]:
    net = sumolib.net.readNet(name)
    lanes = []
    for e in net.getEdges():
        for l in e.getLanes():
            (x0, y0), (x1, y1) = l.getShape()[0], l.getShape()[-1]
            lanes.append([e.getID(), l.getIndex(), l.getWidth(), x0, y0, x1, y1])
    out[name] = lanes
print(json.dumps(out))
"#;
    let dir = manifest_dir().join("sumo_networks");
    let nets = ["two_lane.net.xml", "three_lane.net.xml"].map(|n| dir.join(n));
    let all: std::collections::BTreeMap<String, Vec<LaneRow>> = python_json(script, &nets);
    for (net, lanes_per_edge) in nets.iter().zip([2, 3]) {
        let lanes = &all[&net.display().to_string()];
        assert_eq!(lanes.len(), 3 * lanes_per_edge, "{net:?}");
        let (mut xmin, mut xmax) = (f64::INFINITY, f64::NEG_INFINITY);
        for (edge, index, width, x0, y0, x1, y1) in lanes {
            assert_eq!(*width, 3.5, "{edge}_{index}");
            // netconvert's defaults: the lanes lie to the right of the edge line (y = 0),
            // lane i of n centred (n - i - 0.5) * 3.5 m below it.
            let y = -3.5 * (lanes_per_edge as f64 - *index as f64 - 0.5);
            assert!(
                (y0 - y).abs() < 1e-6 && (y1 - y).abs() < 1e-6,
                "{edge}_{index}"
            );
            assert!(x1 > x0);
            xmin = xmin.min(*x0);
            xmax = xmax.max(*x1);
        }
        // normalised by netconvert: the network starts at x = 0 (the run-in's start)
        assert_eq!((xmin, xmax), (0.0, 2000.0));
    }
}
