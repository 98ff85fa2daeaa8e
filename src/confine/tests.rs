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

// ---- configurations ----

fn refused_cfg(xml: &str) -> InputRejected {
    match check_sumocfg(xml) {
        Ok(cfg) => panic!("accepted: {cfg:?}\n{xml}"),
        Err(e) => e,
    }
}

/// A configuration as netedit and osmWebWizard write it, with `body` added to its
/// `<processing>` section.
fn sumocfg_with(processing: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2025-03-12 10:41:07 by Eclipse SUMO netedit Version 1.22.0
-->

<configuration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/sumoConfiguration.xsd">

    <input>
        <net-file value="motorway.net.xml"/>
        <route-files value="demand/cars.rou.xml,demand/trucks.rou.xml"/>
        <additional-files value="vtypes.add.xml, detectors.add.xml"/>
    </input>

    <time>
        <begin value="25200"/>
        <end value="07:30:00"/>
        <step-length value="0.1"/>
    </time>

    <processing>
        <ignore-route-errors value="true"/>
        <time-to-teleport value="-1"/>
        <lanechange.duration value="3"/>
        {processing}
    </processing>

    <routing>
        <routing-algorithm value="dijkstra"/>
    </routing>

    <report>
        <verbose value="true"/>
        <duration-log.statistics value="true"/>
        <no-step-log value="true"/>
    </report>

    <random_number>
        <seed value="42"/>
    </random_number>

    <gui_only>
        <gui-settings-file value="/home/me/settings.xml"/>
        <start value="true"/>
    </gui_only>

</configuration>
"#
    )
}

#[test]
fn a_typical_configuration_is_read() {
    let cfg = check_sumocfg(&sumocfg_with("")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        cfg,
        ScenarioConfig {
            net_file: "motorway.net.xml".into(),
            route_files: vec!["demand/cars.rou.xml".into(), "demand/trucks.rou.xml".into()],
            additional_files: vec!["vtypes.add.xml".into(), "detectors.add.xml".into()],
            begin_s: Some(25200.0),
            end_s: Some(27000.0),
            step_length_s: Some(0.1),
            seed: Some(42),
            passed: vec![
                ("ignore-route-errors".into(), "true".into()),
                ("lanechange.duration".into(), "3".into()),
                ("routing-algorithm".into(), "dijkstra".into()),
                ("verbose".into(), "true".into()),
                ("duration-log.statistics".into(), "true".into()),
                ("no-step-log".into(), "true".into()),
            ],
            replaced: vec!["time-to-teleport".into()],
        }
    );

    // Options directly under the root, the older root name, time forms, space-separated
    // lists, and no optional settings.
    let cfg = check_sumocfg(
        "<sumoConfiguration>\n  <net-file value=\"net.net.xml\"/>\n  \
         <route-files value=\" a.rou.xml  100#1-AddedOnRampEdge.rou.xml ,,\"/>\n  \
         <begin value=\"07:00:00\"/>\n  <end value=\"1:00:00:00.5\"/>\n  \
         <threads value=\"4\"/>\n</sumoConfiguration>",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cfg.net_file, "net.net.xml");
    assert_eq!(
        cfg.route_files,
        ["a.rou.xml", "100#1-AddedOnRampEdge.rou.xml"]
    );
    assert!(cfg.additional_files.is_empty());
    assert_eq!(cfg.begin_s, Some(25200.0));
    assert_eq!(cfg.end_s, Some(86400.5));
    assert_eq!((cfg.step_length_s, cfg.seed), (None, None));
    assert_eq!(cfg.replaced, ["threads"]);
    assert!(cfg.passed.is_empty());
}

#[test]
fn configuration_outputs_and_devices_are_refused_by_name() {
    for (body, option) in [
        (
            "<output><fcd-output value=\"/tmp/x\"/></output>",
            "fcd-output",
        ),
        ("<output><precision value=\"3\"/></output>", "precision"),
        ("<tripinfo-output value=\"trips.xml\"/>", "tripinfo-output"),
        ("<fcd-output.geo value=\"true\"/>", "fcd-output.geo"),
        ("<summary-output value=\"s.xml\"/>", "summary-output"),
        ("<save-state.times value=\"100\"/>", "save-state.times"),
        ("<log value=\"sumo.log\"/>", "log"),
        ("<error-log value=\"err.txt\"/>", "error-log"),
    ] {
        // An <output> section at the root, as SUMO writes it; other options in <processing>.
        let xml = if body.starts_with("<output>") {
            sumocfg_with("").replace("    <report>", &format!("    {body}\n    <report>"))
        } else {
            sumocfg_with(body)
        };
        let e = refused_cfg(&xml);
        assert_eq!(e.kind, FileKind::Config);
        assert_eq!(e.element.as_deref(), Some(option), "{e}");
        assert!(e.reason.contains("run directory"), "{e}");
        assert!(e.to_string().contains(&format!("<{option}>")), "{e}");
    }
    let e = refused_cfg(&sumocfg_with("<device.ssm.probability value=\"1\"/>"));
    assert_eq!(e.element.as_deref(), Some("device.ssm.probability"));
    assert!(e.reason.contains("devices"), "{e}");
    assert_eq!(e.line, 24, "{e}");
}

#[test]
fn configuration_files_must_stay_in_the_scenario() {
    for bad in ["../x.rou.xml", "/etc/x.rou.xml"] {
        let xml = sumocfg_with("").replace("demand/trucks.rou.xml", bad);
        let e = refused_cfg(&xml);
        assert_eq!(e.element.as_deref(), Some("route-files"), "{e}");
        assert_eq!(e.attribute.as_deref(), Some("value"), "{e}");
        assert!(e.reason.contains(bad), "{e}");
        assert_eq!(e.line, 10, "{e}");
    }
    let e = refused_cfg(&sumocfg_with("").replace("motorway.net.xml", "C:\\nets\\m.net.xml"));
    assert_eq!(e.element.as_deref(), Some("net-file"), "{e}");

    // Other files SUMO would read.
    for (body, option) in [
        ("<load-state value=\"state.xml\"/>", "load-state"),
        ("<weight-files value=\"w.xml\"/>", "weight-files"),
        ("<phemlight-path value=\"/opt/phem\"/>", "phemlight-path"),
        (
            "<configuration-file value=\"other.sumocfg\"/>",
            "configuration-file",
        ),
        ("<junction-taz value=\"true\"/>", "junction-taz"),
        ("<remote-port value=\"8813\"/>", "remote-port"),
        ("<random value=\"true\"/>", "random"),
    ] {
        let e = refused_cfg(&sumocfg_with(body));
        assert_eq!(e.element.as_deref(), Some(option), "{e}");
    }
    // A gui-only option outside <gui_only>.
    let e = refused_cfg(&sumocfg_with("<gui-settings-file value=\"gui.xml\"/>"));
    assert_eq!(e.element.as_deref(), Some("gui-settings-file"), "{e}");
    assert!(e.reason.contains("read or write a file"), "{e}");
}

#[test]
fn configuration_refusals_name_what_is_wrong() {
    // No network.
    let e = refused_cfg(
        "<configuration>\n<input>\n<route-files value=\"a.rou.xml\"/>\n</input>\n\
         </configuration>",
    );
    assert_eq!((e.element.as_deref(), e.line), (Some("configuration"), 1));
    assert!(e.reason.contains("net-file"), "{e}");

    // DOCTYPE; text; wrong root; foreign schema location.
    let e = refused_cfg(
        "<?xml version=\"1.0\"?>\n<!DOCTYPE configuration [<!ENTITY n \"x.net.xml\">]>\n\
         <configuration><net-file value=\"&n;\"/></configuration>",
    );
    assert_eq!((e.element.as_deref(), e.line), (None, 2), "{e}");
    assert!(e.reason.contains("DOCTYPE"), "{e}");
    let e = refused_cfg("<configuration><net-file>net.net.xml</net-file></configuration>");
    assert_eq!(e.element.as_deref(), Some("net-file"), "{e}");
    let e = refused_cfg(&read("sumo_networks/paper-low.rou.xml"));
    assert!(e.reason.contains("<configuration> as its root"), "{e}");
    let e = refused_cfg(&sumocfg_with("").replace(
        "http://sumo.dlr.de/xsd/sumoConfiguration.xsd",
        "file:///tmp/x.xsd",
    ));
    assert_eq!(
        e.attribute.as_deref(),
        Some("xsi:noNamespaceSchemaLocation")
    );

    // Unknown option; a passed option whose value looks like a path.
    let e = refused_cfg(&sumocfg_with("<astar.all-distances value=\"d.xml\"/>"));
    assert_eq!(e.element.as_deref(), Some("astar.all-distances"));
    assert!(e.reason.contains("not an option lcsim accepts"), "{e}");
    assert!(e.reason.contains("max-depart-delay"), "{e}");
    let e = refused_cfg(&sumocfg_with("<scale value=\"/tmp/x\"/>"));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("scale"), Some("value"))
    );

    // The option's form.
    let e = refused_cfg(&sumocfg_with("<scale v=\"2\"/>"));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("scale"), Some("v"))
    );
    let e = refused_cfg(&sumocfg_with("<scale/>"));
    assert!(e.reason.contains("no value"), "{e}");
    let e = refused_cfg(&sumocfg_with("<scale value=\"2\"/><scale value=\"3\"/>"));
    assert!(e.reason.contains("twice"), "{e}");

    // Times and seeds.
    for (option, value) in [
        ("begin", "-5"),
        ("end", "inf"),
        ("end", "NaN"),
        ("begin", "7h"),
        ("begin", "07:61:00"),
        ("step-length", "0"),
        ("seed", "-1"),
        ("seed", "2147483648"),
        ("seed", "1.5"),
    ] {
        let xml = format!(
            "<configuration><net-file value=\"n.net.xml\"/><{option} value=\"{value}\"/>\
             </configuration>"
        );
        let e = refused_cfg(&xml);
        assert_eq!(e.element.as_deref(), Some(option), "{value}: {e}");
        assert!(e.reason.contains(value), "{e}");
    }
    let cfg = check_sumocfg(
        "<configuration><net-file value=\"n.net.xml\"/><seed value=\"2147483647\"/>\
         <step-length value=\"0.05\"/></configuration>",
    )
    .unwrap();
    assert_eq!(
        (cfg.seed, cfg.step_length_s),
        (Some(2147483647), Some(0.05))
    );
}

#[test]
fn scenario_paths() {
    for ok in [
        "net.net.xml",
        "demand/cars.rou.xml",
        "vtypes.add.xml",
        "100#1-AddedOnRampEdge.rou.xml",
        "a/b/c/d/e/f/g/h.xml",
        "osm.passenger.trips.xml",
        ".hidden.rou.xml",
    ] {
        check_scenario_path(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
    }
    for (bad, says) in [
        ("", "empty"),
        ("/etc/x.rou.xml", "absolute"),
        ("C:\\x.rou.xml", "Windows"),
        ("c:x", "Windows"),
        ("\\\\server\\x", "absolute"),
        ("~/x.xml", "home"),
        ("../x.rou.xml", "leaves the scenario's folder"),
        ("demand/../../x.xml", "leaves the scenario's folder"),
        ("./x.xml", "`.`"),
        ("a//b.xml", "empty folder"),
        ("a\\b.xml", "backslash"),
        ("demand/", "folder"),
        ("http://example.org/x.xml", "URL"),
        ("file:x.xml", "URL"),
        ("a b.xml", "' '"),
        ("a;b.xml", "';'"),
        ("x$(id).xml", "'$'"),
        ("-x.xml", "option"),
        ("a/b/c/d/e/f/g/h/i.xml", "levels"),
    ] {
        let e = check_scenario_path(bad).expect_err(bad);
        assert!(e.contains(says), "{bad}: {e}");
        if !bad.is_empty() {
            assert!(e.contains(&format!("`{bad}`")), "{bad}: {e}");
        }
    }
    assert!(check_scenario_path(&"a".repeat(201)).is_err());
    assert!(check_scenario_path(&"a".repeat(200)).is_ok());
}

// ---- additional files ----

fn refused_add(xml: &str) -> InputRejected {
    match check_additional(xml) {
        Ok(out) => panic!("accepted ({out:?}):\n{xml}"),
        Err(e) => e,
    }
}

const ADDITIONAL: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <vTypeDistribution id="mix">
        <vType id="car" accel="2.6" decel="4.5" sigma="0.5" length="4.5" maxSpeed="36.1" probability="0.8"/>
        <vType id="truck" vClass="truck" length="12" maxSpeed="25" probability="0.2"
               emissionClass="HBEFA3/HDV_D_EU4"/>
    </vTypeDistribution>
    <route id="main" edges="e0 e1 e2"/>
    <flow id="bg" type="mix" route="main" begin="0" end="3600" vehsPerHour="1800"/>
    <inductionLoop id="e1_0" lane="e1_0" pos="100" period="60" file="e1.xml"/>
    <e1Detector id='e1_1' lane='e1_1' pos='100' freq='60' file='out/e1 &amp; more.xml' friendlyPos='true'/>
    <instantInductionLoop id="i0" lane="e2_0" pos="10" file="/tmp/instant.xml"/>
    <laneAreaDetector id="e2_0" lane="e1_0" pos="0" endPos="200" period="60" file="e2.xml" jamThreshold="10"/>
    <edgeData id="ed" period="300" file="edgedata.xml" excludeEmpty="true" type="performance"/>
    <laneData id="ld" file="lanedata.xml" withInternal="false"/>
    <variableSpeedSign id="vss" lanes="e1_0 e1_1">
        <step time="0" speed="33.3"/>
        <step time="600" speed="22.2"/>
    </variableSpeedSign>
    <tlLogic id="j1" type="static" programID="lcsim" offset="0">
        <phase duration="31" state="GGrr"/>
        <phase duration="4" state="yyrr"/>
        <param key="note" value="fixed time"/>
    </tlLogic>
</additional>
"#;

#[test]
fn an_additional_file_returns_its_outputs() {
    let outputs = check_additional(ADDITIONAL).unwrap_or_else(|e| panic!("{e}"));
    let seen: Vec<(&str, Option<&str>, &str)> = outputs
        .iter()
        .map(|o| (o.element.as_str(), o.id.as_deref(), o.value.as_str()))
        .collect();
    assert_eq!(
        seen,
        [
            ("inductionLoop", Some("e1_0"), "e1.xml"),
            ("e1Detector", Some("e1_1"), "out/e1 & more.xml"),
            ("instantInductionLoop", Some("i0"), "/tmp/instant.xml"),
            ("laneAreaDetector", Some("e2_0"), "e2.xml"),
            ("edgeData", Some("ed"), "edgedata.xml"),
            ("laneData", Some("ld"), "lanedata.xml"),
        ]
    );
    // The range is the raw text between the quotes.
    assert_eq!(&ADDITIONAL[outputs[0].range.clone()], "e1.xml");
    assert_eq!(
        &ADDITIONAL[outputs[1].range.clone()],
        "out/e1 &amp; more.xml"
    );

    // Redirected: the values replaced (escaped), every other byte kept.
    let mut n = 0;
    let out = redirect_outputs(ADDITIONAL, &outputs, &mut |o| {
        n += 1;
        format!(
            "run/{}\"&'<{}.xml",
            o.element,
            o.id.as_deref().unwrap_or("")
        )
    });
    assert_eq!(n, outputs.len());
    let mut expected = ADDITIONAL.to_string();
    for o in outputs.iter().rev() {
        let id = o.id.as_deref().unwrap_or("");
        expected.replace_range(
            o.range.clone(),
            &format!("run/{}&quot;&amp;&apos;&lt;{id}.xml", o.element),
        );
    }
    assert_eq!(out, expected);
    let again = check_additional(&out).unwrap_or_else(|e| panic!("{e}\n{out}"));
    assert_eq!(again.len(), outputs.len());
    assert_eq!(again[1].value, "run/e1Detector\"&'<e1_1.xml");
    assert_eq!(again[1].id, outputs[1].id);
    // Nothing to redirect: unchanged.
    assert_eq!(
        redirect_outputs(ADDITIONAL, &[], &mut |_| unreachable!()),
        ADDITIONAL
    );
}

#[test]
fn additional_refusals_name_what_is_wrong() {
    let with =
        |extra: &str| ADDITIONAL.replace("</additional>", &format!("{extra}\n</additional>"));
    let last_line = ADDITIONAL.lines().count() as u32;

    let e = refused_add(&with(
        "<edgeData id=\"x\" file=\"x.xml\" edgesFile=\"edges.txt\"/>",
    ));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref(), e.line),
        (Some("edgeData"), Some("edgesFile"), last_line)
    );
    assert!(e.reason.contains("another file"), "{e}");

    let e = refused_add(&with("<include href=\"more.add.xml\"/>"));
    assert_eq!(e.element.as_deref(), Some("include"), "{e}");
    assert!(e.reason.contains("another file"), "{e}");

    let e = refused_add(&with(
        "<rerouter id=\"r\" edges=\"e1\"><interval begin=\"0\" end=\"10\"/></rerouter>",
    ));
    assert_eq!(e.element.as_deref(), Some("rerouter"), "{e}");
    assert!(e.reason.contains("not supported by lcsim yet"), "{e}");

    for el in [
        "busStop",
        "calibrator",
        "routeProbe",
        "vaporizer",
        "e3Detector",
        "poly",
    ] {
        let e = refused_add(&with(&format!("<{el} id=\"x\"/>")));
        assert_eq!(e.element.as_deref(), Some(el), "{e}");
        assert!(!e.reason.contains("not one of the elements"), "{e}");
    }
    let e = refused_add(&with("<WAUT id=\"w\" refTime=\"0\" startProg=\"p\"/>"));
    assert!(e.reason.contains("not one of the elements"), "{e}");

    // Device params on a vType, as in route files.
    let e = refused_add(&ADDITIONAL.replace(
        "probability=\"0.8\"/>",
        "probability=\"0.8\"><param key=\"has.ssm.device\" value=\"true\"/></vType>",
    ));
    assert_eq!(e.param_key.as_deref(), Some("has.ssm.device"), "{e}");
    assert_eq!(e.kind, FileKind::Additional);
    assert_eq!(e.line, 4, "{e}");

    // Files a speed sign or a mean data reads, an empty output, a foreign mean data type.
    let e = refused_add(&ADDITIONAL.replace(
        "lanes=\"e1_0 e1_1\">",
        "lanes=\"e1_0 e1_1\" file=\"steps.xml\">",
    ));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("variableSpeedSign"), Some("file"))
    );
    let e = refused_add(&ADDITIONAL.replace("file=\"e2.xml\"", "file=\"\""));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("laneAreaDetector"), Some("file"))
    );
    let e = refused_add(&ADDITIONAL.replace("type=\"performance\"", "type=\"custom\""));
    assert_eq!(e.attribute.as_deref(), Some("type"), "{e}");

    // Actuated traffic lights; path-like values outside `file`.
    let e = refused_add(&ADDITIONAL.replace("type=\"static\"", "type=\"actuated\""));
    assert_eq!(
        (e.element.as_deref(), e.attribute.as_deref()),
        (Some("tlLogic"), Some("type"))
    );
    assert!(e.reason.contains("detector"), "{e}");
    let e = refused_add(&ADDITIONAL.replace("lane=\"e2_0\"", "lane=\"../e2_0\""));
    assert_eq!(e.attribute.as_deref(), Some("lane"), "{e}");

    // DOCTYPE; wrong root.
    let e = refused_add("<!DOCTYPE additional>\n<additional/>");
    assert!(e.reason.contains("DOCTYPE"), "{e}");
    let e = refused_add(&read("sumo_networks/paper-low.rou.xml"));
    assert!(e.reason.contains("<additional> as its root"), "{e}");
}
