//! Checker tests on real netconvert output and on route files written the way SUMO users
//! write them; every refusal test names what must be named.

use super::*;
use std::path::Path;
#[cfg(feature = "sumo")]
use std::{path::PathBuf, process::Command};

fn manifest() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(manifest().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn refused_routes(xml: &str) -> InputRejected {
    match check_routes(xml) {
        Ok(()) => panic!("accepted:\n{xml}"),
        Err(e) => e,
    }
}

fn refused_net(xml: &str) -> InputRejected {
    match check_net(xml) {
        Ok(()) => panic!("accepted:\n{xml}"),
        Err(e) => e,
    }
}

fn routes_with(vehicle_body: &str) -> String {
    format!(
        "<routes>\n  <route id=\"m\" edges=\"e0 e1 e2\"/>\n  \
         <vehicle id=\"v\" route=\"m\" depart=\"0\">\n    {vehicle_body}\n  </vehicle>\n</routes>\n"
    )
}

// ---- nets ----

#[test]
fn committed_networks_pass() {
    for rel in [
        "sumo_networks/two_lane.net.xml",
        "sumo_networks/three_lane.net.xml",
        "tests/data/confine/junctions.net.xml",
    ] {
        check_net(&read(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    }
}

#[cfg(feature = "sumo")]
fn venv_tool(name: &str) -> PathBuf {
    let p = manifest().join(".venv/bin").join(name);
    assert!(p.exists(), "{} missing: run `make setup`", p.display());
    p
}

#[cfg(feature = "sumo")]
fn run(cmd: &mut Command) {
    let out = cmd.output().expect("spawn");
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Nets generated now, with netconvert's and netgenerate's defaults plus the options that
/// bring in more elements (roundabouts, opposite-direction lanes, sidewalks and crossings,
/// typed edges with stop offsets and params, actuated traffic lights).
// netconvert and netgenerate come with the SUMO venv, which only the `sumo` feature needs.
#[cfg(feature = "sumo")]
#[test]
fn nets_generated_by_netconvert_and_netgenerate_pass() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let w = |name: &str, text: &str| std::fs::write(d.join(name), text).unwrap();
    w(
        "ramp.nod.xml",
        r#"<nodes><node id="m0" x="0" y="0"/><node id="m1" x="500" y="0" type="zipper"/>
           <node id="m2" x="1000" y="0" type="traffic_light" tlType="actuated"/>
           <node id="o" x="300" y="-80"/></nodes>"#,
    );
    w(
        "ramp.edg.xml",
        r#"<edges>
           <edge id="mw1" from="m0" to="m1" numLanes="2" speed="33.3" type="motorway">
             <stopOffset value="2" vClasses="bicycle"/><param key="origId" value="A1"/>
             <lane index="0" speed="30" changeLeft="passenger"><param key="k" value="v"/></lane>
           </edge>
           <edge id="mw2" from="m1" to="m2" numLanes="3" speed="33.3" priority="3"/>
           <edge id="on" from="o" to="m1" numLanes="1" speed="22" name="A1/A2 on-ramp"/>
           </edges>"#,
    );
    w(
        "ramp.typ.xml",
        r#"<types><type id="motorway" numLanes="2" speed="33.3" priority="5" oneway="1">
           <restriction vClass="truck" speed="22"/></type></types>"#,
    );
    w(
        "rb.nod.xml",
        r#"<nodes><node id="a" x="0" y="30"/><node id="b" x="30" y="0"/>
           <node id="c" x="0" y="-30"/><node id="d" x="-30" y="0"/>
           <node id="A" x="0" y="200"/><node id="B" x="200" y="0"/></nodes>"#,
    );
    w(
        "rb.edg.xml",
        r#"<edges><edge id="ab" from="a" to="b"/><edge id="bc" from="b" to="c"/>
           <edge id="cd" from="c" to="d"/><edge id="da" from="d" to="a"/>
           <edge id="Aa" from="A" to="a"/><edge id="aA" from="a" to="A"/>
           <edge id="Bb" from="B" to="b"/><edge id="bB" from="b" to="B"/>
           <roundabout nodes="a b c d" edges="ab bc cd da"/></edges>"#,
    );
    w(
        "opp.nod.xml",
        r#"<nodes><node id="a" x="0" y="0"/><node id="b" x="500" y="0"/></nodes>"#,
    );
    w(
        "opp.edg.xml",
        r#"<edges><edge id="ab" from="a" to="b" spreadType="center"/>
           <edge id="ba" from="b" to="a" spreadType="center"/></edges>"#,
    );
    let netconvert = venv_tool("netconvert");
    let nc = |args: &[&str]| {
        run(Command::new(&netconvert).current_dir(d).args(args));
    };
    nc(&[
        "-n",
        "ramp.nod.xml",
        "-e",
        "ramp.edg.xml",
        "-o",
        "ramp.net.xml",
    ]);
    nc(&[
        "-n",
        "ramp.nod.xml",
        "-e",
        "ramp.edg.xml",
        "-t",
        "ramp.typ.xml",
        "-o",
        "typed.net.xml",
        "--sidewalks.guess",
        "--crossings.guess",
    ]);
    nc(&["-n", "rb.nod.xml", "-e", "rb.edg.xml", "-o", "rb.net.xml"]);
    nc(&[
        "-n",
        "opp.nod.xml",
        "-e",
        "opp.edg.xml",
        "-o",
        "opp.net.xml",
        "--opposites.guess",
    ]);
    run(Command::new(venv_tool("netgenerate")).current_dir(d).args([
        "--grid",
        "--grid.number",
        "3",
        "-j",
        "traffic_light",
        "--tls.default-type",
        "actuated",
        "-o",
        "grid.net.xml",
    ]));
    let mut seen = std::collections::BTreeSet::new();
    for net in ["ramp", "typed", "rb", "opp", "grid"] {
        let xml = std::fs::read_to_string(d.join(format!("{net}.net.xml"))).unwrap();
        check_net(&xml).unwrap_or_else(|e| panic!("{net}.net.xml: {e}"));
        let doc = roxmltree::Document::parse(&xml).unwrap();
        seen.extend(doc.descendants().map(|n| n.tag_name().name().to_string()));
    }
    // The generated nets really exercise the allowlist's less common elements.
    for el in [
        "roundabout",
        "neigh",
        "stopOffset",
        "type",
        "restriction",
        "tlLogic",
        "request",
        "param",
    ] {
        assert!(seen.contains(el), "no <{el}> generated: {seen:?}");
    }
}

#[test]
fn net_refusals_name_what_is_wrong() {
    let net = read("sumo_networks/two_lane.net.xml");
    // An <include> after the location.
    // Inserted before <location>, i.e. inside <net> and not in netconvert's header comment.
    let with = |extra: &str| net.replacen("<location", &format!("{extra}\n    <location"), 1);
    let e = refused_net(&with("<include href=\"/etc/passwd\"/>"));
    assert_eq!(e.element.as_deref(), Some("include"), "{e}");
    assert!(e.to_string().contains("another file"), "{e}");

    // Actuated-light detector output param inside a tlLogic.
    let tls = "<net version=\"1.20\">\n<tlLogic id=\"c\" type=\"actuated\" programID=\"0\" \
               offset=\"0\">\n<phase duration=\"30\" state=\"G\"/>\n\
               <param key=\"file\" value=\"det.xml\"/>\n</tlLogic>\n</net>";
    let e = refused_net(tls);
    assert_eq!(e.element.as_deref(), Some("param"), "{e}");
    assert_eq!(e.line, 4);
    assert!(e.reason.contains("<tlLogic>"), "{e}");

    // A file-like param key on an edge.
    let e = refused_net(&net.replacen(
        "<lane id=\"e0_0\"",
        "<param key=\"output\" value=\"x\"/><lane id=\"e0_0\"",
        1,
    ));
    assert_eq!(e.param_key.as_deref(), Some("output"), "{e}");

    // Unknown attribute on a lane; path-like value in a known one.
    let e = refused_net(&net.replacen("<lane id=\"e0_0\"", "<lane file=\"x\" id=\"e0_0\"", 1));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("lane"), Some("file"))
    );
    let e = refused_net(&net.replacen("id=\"e0_0\"", "id=\"../e0_0\"", 1));
    assert_eq!(e.attribute.as_deref(), Some("id"), "{e}");
    assert!(e.reason.contains("file path"), "{e}");

    // A schema location that is not SUMO's.
    let e = refused_net(&net.replacen(
        "http://sumo.dlr.de/xsd/net_file.xsd",
        "file:///etc/net_file.xsd",
        1,
    ));
    assert_eq!(
        e.attribute.as_deref(),
        Some("xsi:noNamespaceSchemaLocation")
    );

    // TAZ and a route file offered as a net.
    let e = refused_net(&with("<taz id=\"t\" edges=\"e0\"/>"));
    assert_eq!(e.element.as_deref(), Some("taz"));
    let e = refused_net(&read("sumo_networks/paper-low.rou.xml"));
    assert!(e.reason.contains("<net> as its root"), "{e}");
}

// ---- route files ----

/// Route files as SUMO users write them, and the committed Table II ones.
#[test]
fn ordinary_route_files_pass() {
    for rel in [
        "sumo_networks/paper-low.rou.xml",
        "sumo_networks/paper-medium.rou.xml",
        "sumo_networks/paper-high.rou.xml",
    ] {
        check_routes(&read(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    }
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- mixed motorway traffic -->
<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <vType id="car" accel="2.6" decel="4.5" emergencyDecel="9" sigma="0.5" tau="1.0" length="4.5"
           minGap="2.5" maxSpeed="36.1" speedFactor="1.1" speedDev="0.1" vClass="passenger"
           guiShape="passenger" color="1,1,0" emissionClass="HBEFA3/PC_G_EU4"
           lcStrategic="1.0" lcCooperative="1.0" lcSpeedGain="1.0" lcKeepRight="1.0"
           lcAssertive="1" lcImpatience="0"/>
    <vType id="truck" vClass="truck" carFollowModel="IDM" delta="4" laneChangeModel="SL2015"
           length="12" maxSpeed="25" lcSublane="1">
        <param key="lcsimRole" value="background"/>
    </vType>
    <vTypeDistribution id="mix">
        <vType id="fast" accel="3" probability="0.3"/>
        <vType id="slow" accel="1.5" probability="0.7"/>
    </vTypeDistribution>
    <route id="main" edges="e0 e1 e2" color="0,1,0"/>
    <routeDistribution id="rd">
        <route id="r1" edges="e0 e1 e2" probability="1"/>
    </routeDistribution>
    <vehicle id="ego" type="car" route="main" depart="0" departLane="best" departPos="base"
             departSpeed="max" arrivalLane="current" arrivalPos="max" arrivalSpeed="current"/>
    <vehicle id="own" depart="1.5" departLane="free" departSpeed="desired">
        <route edges="e0 e1 e2"/>
        <stop lane="e1_0" endPos="100" duration="10" parking="false"/>
        <param key="note" value="stops once"/>
    </vehicle>
    <flow id="f" type="mix" route="main" begin="0" end="3600" vehsPerHour="1200" departLane="random" departSpeed="random"/>
    <flow id="p" type="truck" from="e0" to="e2" begin="0" end="600" probability="0.1"/>
    <flow id="n" begin="0" end="600" number="20" route="rd"/>
    <interval begin="0" end="100">
        <flow id="g" route="main" period="exp(0.2)"/>
    </interval>
    <trip id="t" depart="5" from="e0" to="e2" via="e1"/>
</routes>
"#;
    check_routes(xml).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn device_params_are_refused_by_key() {
    for key in [
        "has.ssm.device",
        "has.fcd.device",
        "device.ssm.file",
        "device.fcd.file",
        "device.emissions.period",
        "Device.SSM.file",
    ] {
        let xml = routes_with(&format!("<param key=\"{key}\" value=\"true\"/>"));
        let e = refused_routes(&xml);
        assert_eq!(e.kind, FileKind::Routes);
        assert_eq!(e.element.as_deref(), Some("param"));
        assert_eq!(e.param_key.as_deref(), Some(key));
        assert_eq!(e.line, 4, "{e}");
        let msg = e.to_string();
        assert!(msg.starts_with("route file, line 4: "), "{msg}");
        assert!(msg.contains(key) && msg.contains("<vehicle>"), "{msg}");
    }
    // On a vType too.
    let e = refused_routes(
        "<routes><vType id=\"t\"><param key=\"has.tripinfo.device\" value=\"1\"/></vType></routes>",
    );
    assert_eq!(e.param_key.as_deref(), Some("has.tripinfo.device"));
}

#[test]
fn generic_params_are_refused_when_they_could_name_files() {
    for (key, value) in [
        ("file", "x"),
        ("outputFile", "x"),
        ("tripinfo-output", "x"),
        ("note", "/tmp/x.xml"),
        ("note", "lcsim.sqlite"),
        ("bad key", "x"),
    ] {
        let xml = routes_with(&format!("<param key=\"{key}\" value=\"{value}\"/>"));
        let e = refused_routes(&xml);
        assert_eq!(e.element.as_deref(), Some("param"), "{key}: {e}");
        assert_eq!(e.param_key.as_deref(), Some(key), "{e}");
    }
    let e = refused_routes(&routes_with("<param key=\"k\"/>"));
    assert!(e.reason.contains("needs a value"), "{e}");
}

#[test]
fn includes_doctypes_and_other_vocabularies_are_refused() {
    let e = refused_routes("<routes>\n<include href=\"other.rou.xml\"/>\n</routes>");
    assert_eq!((e.element.as_deref(), e.line), (Some("include"), 2));

    let e = refused_routes(
        "<routes xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n\
         <xi:include href=\"/etc/passwd\" parse=\"text\"/>\n</routes>",
    );
    assert_eq!(e.element.as_deref(), Some("include"));
    assert!(e.reason.contains("XInclude"), "{e}");

    let e = refused_routes(
        "<?xml version=\"1.0\"?>\n<!DOCTYPE routes [\n<!ENTITY x SYSTEM \"/etc/passwd\">\n]>\n\
         <routes><vType id=\"&x;\"/></routes>",
    );
    assert_eq!((e.element.as_deref(), e.line), (None, 2), "{e}");
    assert!(e.to_string().contains("DOCTYPE"), "{e}");

    // An undeclared entity is not expanded either.
    let e = refused_routes("<routes><vType id=\"&x;\"/></routes>");
    assert!(e.reason.contains("well-formed"), "{e}");

    let e = refused_routes("<routes><?sumo run?></routes>");
    assert!(e.reason.contains("processing instructions"), "{e}");
    let e = refused_routes("<routes>text</routes>");
    assert_eq!(e.element.as_deref(), Some("routes"));
}

#[test]
fn unknown_and_output_ish_things_are_refused() {
    // Unknown element, and a known one in the wrong place.
    let e = refused_routes("<routes>\n  <vehicleProbe id=\"p\"/>\n</routes>");
    assert_eq!((e.element.as_deref(), e.line), (Some("vehicleProbe"), 2));
    let e = refused_routes("<routes><stop lane=\"e0_0\" duration=\"1\"/></routes>");
    assert!(e.reason.contains("only directly inside"), "{e}");

    // Unknown attribute; an emissions-output-ish one; a device-equipping one; a file one.
    for attr in ["colour", "emissions", "reroute", "emissionsOutput"] {
        let xml = format!(
            "<routes><vehicle id=\"v\" depart=\"0\" {attr}=\"true\"><route edges=\"e0\"/>\
             </vehicle></routes>"
        );
        let e = refused_routes(&xml);
        assert_eq!(
            (e.element.as_deref(), e.attribute.as_deref()),
            (Some("vehicle"), Some(attr))
        );
        assert!(
            e.to_string()
                .contains(&format!("attribute \"{attr}\" of <vehicle>")),
            "{e}"
        );
    }
    let e = refused_routes("<routes><vType id=\"t\" imgFile=\"car.png\"/></routes>");
    assert_eq!(e.attribute.as_deref(), Some("imgFile"));

    // Path-like values in attributes that never name files.
    let e = refused_routes("<routes><route id=\"/tmp/r\" edges=\"e0\"/></routes>");
    assert_eq!(e.attribute.as_deref(), Some("id"));
    let e = refused_routes("<routes><vType id=\"t\" emissionClass=\"../../x\"/></routes>");
    assert_eq!(e.attribute.as_deref(), Some("emissionClass"));

    // Stops at additional-file infrastructure.
    let e = refused_routes(&routes_with("<stop busStop=\"b\" duration=\"5\"/>"));
    assert_eq!(e.attribute.as_deref(), Some("busStop"));

    // Attributes from another namespace.
    let e =
        refused_routes("<routes xmlns:x=\"urn:x\"><vType id=\"t\" x:file=\"/tmp/y\"/></routes>");
    assert_eq!(e.attribute.as_deref(), Some("file"));
}

#[test]
fn persons_are_refused_with_a_reason() {
    let e = refused_routes(
        "<routes>\n<person id=\"p\" depart=\"0\"><walk edges=\"e0 e1\"/></person>\n</routes>",
    );
    assert_eq!((e.element.as_deref(), e.line), (Some("person"), 2));
    assert!(e.reason.contains("not part of a lcsim scenario"), "{e}");
    let e = refused_routes("<routes><personFlow id=\"p\" begin=\"0\"/></routes>");
    assert_eq!(e.element.as_deref(), Some("personFlow"));
}

#[test]
fn malformed_xml_and_wrong_roots_are_refused() {
    let e = refused_routes("<routes><vehicle id=\"v\"></routes>");
    assert!(e.reason.contains("well-formed"), "{e}");
    assert!(e.element.is_none());
    let e = refused_routes(&read("sumo_networks/two_lane.net.xml"));
    assert_eq!(e.element.as_deref(), Some("net"));
    assert!(e.reason.contains("<routes> as its root"), "{e}");
}
