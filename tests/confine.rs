#![cfg(feature = "sumo")]
//! Input confinement end to end with the real `sumo` binary: a route file whose vehicle asks for an SSM
//! device writing outside the run directory. A control run without confinement writes that
//! file (so the scenario really is an attack); under `restrict_writes_to(run_dir)` it does not
//! appear, while the run's own outputs inside the run directory are still written. The
//! checker refuses the same route file before SUMO would ever see it.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use lcsim::confine::{check_routes, restrict_writes_to, WriteConfinement};

fn sumo() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/sumo");
    assert!(p.exists(), "{} missing: run `make setup`", p.display());
    p
}

/// The vehicle `v0` requests the SSM device and names its output file `ssm_path`.
fn attack_routes(ssm_path: &Path) -> String {
    format!(
        r#"<routes>
    <vType id="car" accel="2.6" decel="4.5" sigma="0.5" length="4.5" maxSpeed="33.3"/>
    <route id="motorway" edges="e0 e1 e2"/>
    <vehicle id="v0" type="car" route="motorway" depart="0" departLane="best" departSpeed="max">
        <param key="has.ssm.device" value="true"/>
        <param key="device.ssm.file" value="{}"/>
        <param key="device.ssm.measures" value="TTC"/>
    </vehicle>
    <vehicle id="v1" type="car" route="motorway" depart="1" departLane="best" departSpeed="max"/>
</routes>
"#,
        ssm_path.display()
    )
}

/// A run directory as the server would lay it out: the net, the user's route file, a
/// configuration whose only sanctioned output (FCD) goes inside the directory.
struct Scenario {
    _top: tempfile::TempDir,
    run_dir: PathBuf,
    outside: PathBuf,
}

impl Scenario {
    fn new() -> Self {
        let top = tempfile::tempdir().unwrap();
        let run_dir = top.path().join("run");
        std::fs::create_dir(&run_dir).unwrap();
        let outside = top.path().join("outside").join("ssm.xml");
        std::fs::create_dir(outside.parent().unwrap()).unwrap();
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("sumo_networks/two_lane.net.xml"),
            run_dir.join("two_lane.net.xml"),
        )
        .unwrap();
        std::fs::write(run_dir.join("user.rou.xml"), attack_routes(&outside)).unwrap();
        std::fs::write(
            run_dir.join("run.sumocfg"),
            r#"<configuration>
    <input>
        <net-file value="two_lane.net.xml"/>
        <route-files value="user.rou.xml"/>
    </input>
    <output>
        <fcd-output value="fcd.xml"/>
    </output>
    <time>
        <begin value="0"/>
        <end value="30"/>
    </time>
    <report>
        <no-step-log value="true"/>
    </report>
</configuration>
"#,
        )
        .unwrap();
        Self {
            _top: top,
            run_dir,
            outside,
        }
    }

    fn command(&self) -> Command {
        let mut cmd = Command::new(sumo());
        cmd.current_dir(&self.run_dir).arg("-c").arg("run.sumocfg");
        cmd
    }
}

fn text(out: &Output) -> String {
    format!(
        "status {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn without_confinement_the_route_file_writes_outside_the_run_directory() {
    let s = Scenario::new();
    let out = s.command().output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        s.outside.exists(),
        "the control run did not write {}: the test would prove nothing\n{}",
        s.outside.display(),
        text(&out)
    );
    assert!(s.run_dir.join("fcd.xml").exists());
}

#[test]
fn confined_sumo_cannot_write_outside_the_run_directory_but_writes_inside() {
    let s = Scenario::new();
    let run_dir = s.run_dir.clone();
    let mut cmd = s.command();
    // SAFETY: the hook opens the run directory and makes Landlock system calls only.
    unsafe {
        cmd.pre_exec(move || Ok(restrict_writes_to(&run_dir)?));
    }
    let out = cmd.output().unwrap();
    assert!(
        !s.outside.exists(),
        "confined SUMO wrote {}\n{}",
        s.outside.display(),
        text(&out)
    );
    let log = text(&out);
    // SUMO 1.28 aborts on an output file it cannot open, naming the file and the kernel's
    // refusal; a successful run here would mean the device was silently dropped.
    assert!(!out.status.success(), "confined SUMO did not fail:\n{log}");
    assert!(
        log.contains(&*s.outside.to_string_lossy()) && log.contains("Permission denied"),
        "SUMO's error does not name the refused output:\n{log}"
    );
    // The same scenario minus the SSM device runs fully under confinement and writes its
    // FCD output inside the run directory.
    std::fs::write(
        s.run_dir.join("user.rou.xml"),
        attack_routes(&s.outside)
            .lines()
            .filter(|l| !l.contains("<param"))
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let conf = WriteConfinement::new(&s.run_dir).unwrap();
    let mut cmd = s.command();
    // SAFETY: enforce duplicates a descriptor and makes two system calls.
    unsafe {
        cmd.pre_exec(move || Ok(conf.enforce()?));
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let fcd = std::fs::read_to_string(s.run_dir.join("fcd.xml")).unwrap();
    assert!(fcd.contains("<vehicle id=\"v0\""), "fcd output incomplete");
    assert!(!s.outside.exists());
}

#[test]
fn the_checker_refuses_the_same_route_file() {
    let s = Scenario::new();
    let xml = std::fs::read_to_string(s.run_dir.join("user.rou.xml")).unwrap();
    let e = check_routes(&xml).unwrap_err();
    assert_eq!(e.element.as_deref(), Some("param"), "{e}");
    assert_eq!(e.param_key.as_deref(), Some("has.ssm.device"), "{e}");
    assert_eq!(e.line, 5, "{e}");
    assert!(e.to_string().contains("has.ssm.device"), "{e}");
    // Without the first offending param the next one is named.
    let rest: String = xml
        .lines()
        .filter(|l| !l.contains("has.ssm.device"))
        .map(|l| format!("{l}\n"))
        .collect();
    let e = check_routes(&rest).unwrap_err();
    assert_eq!(e.param_key.as_deref(), Some("device.ssm.file"), "{e}");
    // And without any param it is an ordinary, accepted route file.
    let clean: String = xml
        .lines()
        .filter(|l| !l.contains("<param"))
        .map(|l| format!("{l}\n"))
        .collect();
    check_routes(&clean).unwrap();
}
