//! The allowlist for users' SUMO configurations (`.sumocfg`).
//!
//! A configuration is a list of SUMO options, `<option-name value="..."/>`, grouped in
//! sections (`<input>`, `<time>`, `<processing>`, ...) or directly under the root; SUMO itself
//! ignores the grouping. lcsim does not hand the user's configuration to SUMO: it writes its
//! own from what [`check_sumocfg`] returns. So an option is accepted only when lcsim knows
//! what to do with it — read it (the input files, the time settings, the seed), pass it on
//! unchanged (a few processing, routing and report options that open no file), or set it
//! itself. Everything else is refused by name: outputs (lcsim writes SUMO's outputs into the
//! run directory itself), devices, state files, TraCI servers, other files, and anything
//! unknown.
//!
//! Sources: SUMO 1.28's `data/xsd/types/sumoConfigurationType.xsd` for the sections and
//! option names, `utils/common/SUMOTime.cpp` for time values.

use roxmltree::Node;

use super::check::{self, is_sumo_schema_url, looks_like_path, FileKind, InputRejected, XSI};

/// What lcsim takes from a user's `.sumocfg`: the files it names (relative to it) and its
/// time settings. Everything else in an accepted configuration is either passed to SUMO
/// unchanged (`passed`) or set by lcsim itself (`replaced`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ScenarioConfig {
    /// `net-file`, as written (a relative path, checked by [`check_scenario_path`]).
    pub net_file: String,
    /// `route-files`, in order.
    pub route_files: Vec<String>,
    /// `additional-files`, in order.
    pub additional_files: Vec<String>,
    /// `begin` (s).
    pub begin_s: Option<f64>,
    /// `end` (s).
    pub end_s: Option<f64>,
    /// `step-length` (s).
    pub step_length_s: Option<f64>,
    /// `seed`.
    pub seed: Option<u32>,
    /// Accepted options lcsim passes to SUMO unchanged: (option name, value).
    pub passed: Vec<(String, String)>,
    /// Accepted options lcsim sets itself, so the configuration's value is not used.
    pub replaced: Vec<String>,
}

/// The root elements SUMO writes: `<configuration>` (sumo, netedit, osmWebWizard) and the
/// older `<sumoConfiguration>`.
const ROOTS: &[&str] = &["configuration", "sumoConfiguration"];

/// The sections of a SUMO configuration. Any other element directly under the root is read
/// as an option.
const SECTIONS: &[&str] = &[
    "input",
    "output",
    "time",
    "processing",
    "routing",
    "report",
    "emissions",
    "communication",
    "battery",
    "example_device",
    "ssm_device",
    "toc_device",
    "driver_state_device",
    "bluelight_device",
    "fcd_device",
    "elechybrid_device",
    "taxi_device",
    "glosa_device",
    "tripinfo_device",
    "vehroutes_device",
    "friction_device",
    "fcd_replay_device",
    "traci_server",
    "mesoscopic",
    "random_number",
    "gui_only",
];

/// Options passed to SUMO unchanged. Each one changes how SUMO simulates or what it prints,
/// never which file it opens; their values are still refused when they look like a path.
const PASSED: &[&str] = &[
    // Processing.
    "ignore-route-errors",
    "max-depart-delay",
    "scale",
    "step-method.ballistic",
    "default.speeddev",
    "default.action-step-length",
    "default.carfollowmodel",
    "default.emergencydecel",
    "lanechange.duration",
    "lanechange.overtake-right",
    "time-to-impatience",
    "extrapolate-departpos",
    "eager-insert",
    "sloppy-insert",
    "random-depart-offset",
    "route-steps",
    "no-internal-links",
    "ignore-junction-blocker",
    "lateral-resolution",
    "max-num-vehicles",
    "emergencydecel.warning-threshold",
    // Routing.
    "routing-algorithm",
    // Report.
    "verbose",
    "no-warnings",
    "no-step-log",
    "step-log.period",
    "duration-log.statistics",
    "duration-log.disable",
];

/// Options lcsim sets on every run, whatever the configuration says. lcsim detects and
/// reports collisions itself, so SUMO must keep colliding vehicles where they are
/// (`collision.*`); its checks follow every vehicle through a jam, so SUMO must not teleport
/// jammed vehicles away (`time-to-teleport*`); and a run must be reproducible from its seed,
/// which one simulation thread guarantees (`threads`).
const REPLACED: &[&str] = &[
    "collision.action",
    "collision.check-junctions",
    "collision.mingap-factor",
    "time-to-teleport",
    "time-to-teleport.highways",
    "threads",
];

const OUTPUT: &str = "it makes SUMO write a file, and lcsim writes SUMO's outputs itself, \
                      into the run directory; remove the option";

const DEVICE: &str = "options starting with \"device.\" equip vehicles with SUMO devices, which \
                      write output files; lcsim records what a run needs itself, so remove it";

const OTHER_FILE: &str = "it makes SUMO read or write a file, and lcsim accepts only the \
                          net-file, route-files and additional-files of a scenario; remove it";

/// What lcsim does with an option.
enum Rule {
    Net,
    Routes,
    Additionals,
    Begin,
    End,
    StepLength,
    Seed,
    Pass,
    Replace,
}

/// The rule for option `name`, or why it is refused; `in_output` when it is inside an
/// `<output>` section.
fn rule(name: &str, in_output: bool) -> Result<Rule, String> {
    let refuse = |why: &str| Err(why.to_string());
    match name {
        "net-file" => return Ok(Rule::Net),
        "route-files" => return Ok(Rule::Routes),
        "additional-files" => return Ok(Rule::Additionals),
        "begin" => return Ok(Rule::Begin),
        "end" => return Ok(Rule::End),
        "step-length" => return Ok(Rule::StepLength),
        "seed" => return Ok(Rule::Seed),
        _ => {}
    }
    if in_output
        || name.ends_with("-output")
        || name.contains("-output.")
        || name.starts_with("save-")
        || name.starts_with("netstate-dump")
        || name.starts_with("precision")
        || matches!(
            name,
            "log" | "log-file" | "message-log" | "error-log" | "output-prefix"
        )
    {
        return refuse(OUTPUT);
    }
    if name.starts_with("device.") || name.starts_with("person-device.") {
        return refuse(DEVICE);
    }
    if name.starts_with("load-state") {
        return refuse(
            "it makes SUMO start from a saved state file; lcsim starts every run from the \
             network and the demand, so remove it",
        );
    }
    match name {
        "random" => {
            return refuse(
                "lcsim seeds every run itself so that it can be repeated; remove \"random\" \
                 (give a fixed seed with <seed value=\"...\"/> if you like)",
            )
        }
        "remote-port" | "num-clients" => {
            return refuse(
                "it makes SUMO wait for TraCI clients, and lcsim connects to SUMO itself; \
                 remove it",
            )
        }
        "junction-taz" => {
            return refuse("traffic assignment zones are not part of a lcsim scenario; remove it")
        }
        "configuration-file" => {
            return refuse(
                "it makes SUMO read another configuration; merge its options into this one \
                 instead",
            )
        }
        _ => {}
    }
    if name == "weight-files" || name.starts_with("weights.") {
        return refuse(
            "edge weights come from weight files, which lcsim does not accept; remove it",
        );
    }
    if name.ends_with("-file")
        || name.ends_with("-files")
        || name.ends_with("-path")
        || name.ends_with("-dir")
    {
        return refuse(OTHER_FILE);
    }
    if PASSED.contains(&name) {
        Ok(Rule::Pass)
    } else if REPLACED.contains(&name) {
        Ok(Rule::Replace)
    } else {
        Err(format!(
            "it is not an option lcsim accepts in a configuration; lcsim takes the input \
             files (net-file, route-files, additional-files), begin, end, step-length, seed \
             and these options: {}; remove it",
            PASSED.join(", ")
        ))
    }
}

/// Checks a user's `.sumocfg` against the allowlist and reads what lcsim needs from it.
///
/// Accepted: a `<configuration>` (or `<sumoConfiguration>`) root with SUMO's schema location,
/// SUMO's sections, and the options lcsim reads, passes or replaces (see the module docs),
/// each as `<name value="..."/>`; `<gui_only>` is accepted and ignored (sumo-gui options do
/// not apply to lcsim's runs). Refused: outputs, devices, state files, TraCI servers, files
/// other than the net, route and additional files, file names that leave the
/// configuration's folder, an option given twice, a configuration without `net-file`,
/// DOCTYPE/ENTITY declarations, processing instructions, text, and anything unknown. The
/// first offence is reported.
pub fn check_sumocfg(xml: &str) -> Result<ScenarioConfig, InputRejected> {
    let doc = check::parse(FileKind::Config, xml)?;
    let reader = Reader { doc: &doc };
    for node in doc.root().children() {
        reader.check_misc(node)?;
    }
    let root = doc.root_element();
    reader.check_root(root)?;
    let mut cfg = ScenarioConfig::default();
    let mut seen: Vec<&str> = Vec::new();
    for child in root.children() {
        if !child.is_element() {
            reader.check_misc(child)?;
            continue;
        }
        let name = child.tag_name().name();
        if !SECTIONS.contains(&name) || child.tag_name().namespace().is_some() {
            reader.check_option(child, false, &mut cfg, &mut seen)?;
            continue;
        }
        if let Some(attr) = child.attributes().next() {
            return Err(reader.reject(
                attr.range().start,
                name,
                Some(attr.name()),
                format!("a section such as <{name}> has no attributes; remove it"),
            ));
        }
        for option in child.children() {
            if !option.is_element() {
                reader.check_misc(option)?;
            } else if name != "gui_only" {
                reader.check_option(option, name == "output", &mut cfg, &mut seen)?;
            }
        }
    }
    // check_scenario_path refuses an empty name, so an empty net_file means none was given.
    if cfg.net_file.is_empty() {
        return Err(reader.reject(
            root.range().start,
            root.tag_name().name(),
            None,
            "it names no network; add <net-file value=\"....net.xml\"/> to its <input> \
             section"
                .to_string(),
        ));
    }
    Ok(cfg)
}

struct Reader<'d, 'i> {
    doc: &'d roxmltree::Document<'i>,
}

impl Reader<'_, '_> {
    fn reject(
        &self,
        pos: usize,
        element: &str,
        attribute: Option<&str>,
        reason: String,
    ) -> InputRejected {
        InputRejected {
            kind: FileKind::Config,
            line: self.doc.text_pos_at(pos).row,
            element: Some(element.to_string()),
            attribute: attribute.map(str::to_string),
            param_key: None,
            reason,
        }
    }

    fn check_misc(&self, node: Node) -> Result<(), InputRejected> {
        check::check_misc(FileKind::Config, self.doc, "configuration", node)
    }

    /// An element from an XML namespace (e.g. `xi:include`), refused.
    fn namespaced(&self, node: Node) -> Option<InputRejected> {
        let ns = node.tag_name().namespace()?;
        Some(self.reject(
            node.range().start,
            node.tag_name().name(),
            None,
            format!(
                "elements from the XML namespace \"{ns}\" are not part of a SUMO \
                 configuration; remove it"
            ),
        ))
    }

    fn check_root(&self, root: Node) -> Result<(), InputRejected> {
        if let Some(e) = self.namespaced(root) {
            return Err(e);
        }
        let name = root.tag_name().name();
        if !ROOTS.contains(&name) {
            return Err(self.reject(
                root.range().start,
                name,
                None,
                "a configuration must have <configuration> as its root element".to_string(),
            ));
        }
        for attr in root.attributes() {
            let pos = attr.range().start;
            match attr.namespace() {
                Some(XSI) if attr.name() == "noNamespaceSchemaLocation" => {
                    if !is_sumo_schema_url(attr.value()) {
                        return Err(self.reject(
                            pos,
                            name,
                            Some("xsi:noNamespaceSchemaLocation"),
                            format!(
                                "\"{}\" is not one of SUMO's own schemas; use \
                                 http://sumo.dlr.de/xsd/sumoConfiguration.xsd as SUMO writes \
                                 it, or remove the attribute",
                                attr.value()
                            ),
                        ));
                    }
                }
                _ => {
                    return Err(self.reject(
                        pos,
                        name,
                        Some(attr.name()),
                        format!(
                            "<{name}> carries no attributes other than \
                             xsi:noNamespaceSchemaLocation; remove it"
                        ),
                    ))
                }
            }
        }
        Ok(())
    }

    /// One option, `<name value="..."/>`: checked and recorded in `cfg`.
    fn check_option<'a>(
        &self,
        node: Node<'a, '_>,
        in_output: bool,
        cfg: &mut ScenarioConfig,
        seen: &mut Vec<&'a str>,
    ) -> Result<(), InputRejected> {
        let pos = node.range().start;
        let name = node.tag_name().name();
        if let Some(e) = self.namespaced(node) {
            return Err(e);
        }
        let refuse = |reason: String| Err(self.reject(pos, name, None, reason));
        if SECTIONS.contains(&name) {
            return refuse(format!(
                "sections do not nest; move <{name}> directly into the root element"
            ));
        }
        let rule = match rule(name, in_output) {
            Ok(rule) => rule,
            Err(reason) => return refuse(reason),
        };
        if let Some(child) = node.children().find(|c| c.is_element()) {
            return Err(self.reject(
                child.range().start,
                name,
                None,
                format!("an option has no child elements; write it as <{name} value=\"...\"/>"),
            ));
        }
        for child in node.children() {
            self.check_misc(child)?;
        }
        if let Some(attr) = node
            .attributes()
            .find(|a| a.name() != "value" || a.namespace().is_some())
        {
            return Err(self.reject(
                attr.range().start,
                name,
                Some(attr.name()),
                format!("an option carries only a value; write it as <{name} value=\"...\"/>"),
            ));
        }
        let Some(value_attr) = node.attribute_node("value") else {
            return refuse(format!(
                "the option has no value; write it as <{name} value=\"...\"/>"
            ));
        };
        if seen.contains(&name) {
            return refuse("the option is given twice; keep one".to_string());
        }
        seen.push(name);
        let value = value_attr.value();
        let bad_value = |reason: String| {
            Err(self.reject(value_attr.range().start, name, Some("value"), reason))
        };
        let time = |what: &str| {
            parse_sumo_time(value).map_err(|why| {
                self.reject(
                    value_attr.range().start,
                    name,
                    Some("value"),
                    format!("\"{value}\" is not a valid {what}: {why}"),
                )
            })
        };
        match rule {
            Rule::Net => {
                let file = value.trim();
                if let Err(why) = check_scenario_path(file) {
                    return bad_value(why);
                }
                cfg.net_file = file.to_string();
            }
            Rule::Routes | Rule::Additionals => {
                let files = split_file_list(value);
                for file in &files {
                    if let Err(why) = check_scenario_path(file) {
                        return bad_value(why);
                    }
                }
                let files = files.into_iter().map(str::to_string).collect();
                if matches!(rule, Rule::Routes) {
                    cfg.route_files = files;
                } else {
                    cfg.additional_files = files;
                }
            }
            Rule::Begin => cfg.begin_s = Some(time("begin time")?),
            Rule::End => cfg.end_s = Some(time("end time")?),
            Rule::StepLength => {
                let step = time("step length")?;
                if step <= 0.0 {
                    return bad_value("the step length must be greater than 0".to_string());
                }
                cfg.step_length_s = Some(step);
            }
            Rule::Seed => match parse_seed(value) {
                Some(seed) => cfg.seed = Some(seed),
                None => {
                    return bad_value(format!(
                        "\"{value}\" is not a valid seed: give a whole number from 0 to \
                         {MAX_SEED}"
                    ))
                }
            },
            Rule::Pass => {
                if looks_like_path(value) {
                    return bad_value(format!(
                        "its value \"{value}\" looks like a file path, and lcsim passes this \
                         option only with a plain value"
                    ));
                }
                cfg.passed.push((name.to_string(), value.to_string()));
            }
            Rule::Replace => cfg.replaced.push(name.to_string()),
        }
        Ok(())
    }
}

/// The entries of a file-list option. SUMO separates them by commas and trims the spaces
/// around each; names separated only by spaces are split too, so that a list meant as
/// several files is read as such (lcsim writes it back comma-separated). Empty entries are
/// dropped.
fn split_file_list(value: &str) -> Vec<&str> {
    value
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|f| !f.is_empty())
        .collect()
}

/// SUMO's largest seed (its random number generators take a non-negative `int`).
const MAX_SEED: u32 = 2_147_483_647;

fn parse_seed(v: &str) -> Option<u32> {
    let v = v.trim();
    if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    v.parse::<u64>()
        .ok()
        .filter(|s| *s <= u64::from(MAX_SEED))
        .map(|s| s as u32)
}

/// A SUMO time value in seconds, as SUMO reads it: plain seconds (`25200`, `0.05`) or
/// `HH:MM:SS` / `D:HH:MM:SS` with optional fractional seconds (`07:00:00` = 25200). Negative
/// and non-finite values are refused: SUMO's `-1` ("no end") is what lcsim does when the
/// option is left out.
pub fn parse_sumo_time(v: &str) -> Result<f64, String> {
    let v = v.trim();
    let number = |s: &str| -> Option<f64> {
        // Digits with at most one decimal point: no signs, exponents, "inf" or "nan".
        let ok = !s.is_empty()
            && s != "."
            && s.bytes().all(|b| b.is_ascii_digit() || b == b'.')
            && s.bytes().filter(|b| *b == b'.').count() <= 1;
        ok.then(|| s.parse::<f64>().ok()).flatten()
    };
    let whole = |s: &str| -> Option<f64> {
        (!s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .then(|| s.parse::<f64>().ok())
            .flatten()
    };
    const FORMS: &str = "give seconds (e.g. 25200 or 0.05), HH:MM:SS or D:HH:MM:SS";
    if v.starts_with('-') {
        return Err("times must not be negative; leave the option out for SUMO's default".into());
    }
    let parts: Vec<&str> = v.split(':').collect();
    let seconds = match parts.as_slice() {
        [s] => number(s),
        [h, m, s] => match (whole(h), whole(m), number(s)) {
            (Some(h), Some(m), Some(s)) if m < 60.0 && s < 60.0 => Some(h * 3600.0 + m * 60.0 + s),
            _ => None,
        },
        [d, h, m, s] => match (whole(d), whole(h), whole(m), number(s)) {
            (Some(d), Some(h), Some(m), Some(s)) if h < 24.0 && m < 60.0 && s < 60.0 => {
                Some(d * 86_400.0 + h * 3600.0 + m * 60.0 + s)
            }
            _ => None,
        },
        _ => None,
    };
    match seconds {
        Some(t) if t.is_finite() => Ok(t),
        _ => Err(FORMS.to_string()),
    }
}

/// Longest file name accepted, in bytes.
const MAX_PATH_LEN: usize = 200;
/// Most folders-plus-file components accepted.
const MAX_COMPONENTS: usize = 8;

/// Checks a file name as a configuration names it: relative, inside the configuration's
/// folder.
///
/// SUMO resolves a configuration's file names relative to the configuration, so a name that
/// stays inside the scenario's folder is one made only of plain folder and file names: no
/// absolute or home paths, drive letters, URLs, `..` or `.`, backslashes, and only letters,
/// digits and `_ . + # @ = -` (what netconvert, netedit and osmWebWizard use; `#` and `@`
/// appear in edge-derived names). The error says what is wrong, with the name.
pub fn check_scenario_path(name: &str) -> Result<(), String> {
    let b = name.as_bytes();
    if name.is_empty() {
        return Err("an empty file name names no file; give the file's name".to_string());
    }
    if name.len() > MAX_PATH_LEN {
        return Err(format!(
            "`{name}` is longer than {MAX_PATH_LEN} bytes; give the file a shorter name"
        ));
    }
    if b.len() >= 2 && b[0].is_ascii_alphabetic() && b[1] == b':' {
        return Err(format!(
            "`{name}` is an absolute Windows path; name the file relative to the \
             configuration's folder"
        ));
    }
    if let Some((scheme, _)) = name.split_once(':') {
        if !scheme.is_empty()
            && scheme
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '.' | '-'))
        {
            return Err(format!(
                "`{name}` is a URL; name a file in the configuration's folder instead"
            ));
        }
    }
    if name.starts_with('/') || name.starts_with('\\') {
        return Err(format!(
            "`{name}` is an absolute path; name the file relative to the configuration's \
             folder"
        ));
    }
    if name.contains('\\') {
        return Err(format!(
            "`{name}` contains a backslash; separate folders with `/`"
        ));
    }
    if name.starts_with('~') {
        return Err(format!(
            "`{name}` names a home directory; name the file relative to the configuration's \
             folder"
        ));
    }
    if name.ends_with('/') {
        return Err(format!("`{name}` names a folder, not a file"));
    }
    let components: Vec<&str> = name.split('/').collect();
    for c in &components {
        match *c {
            "" => {
                return Err(format!(
                    "`{name}` has an empty folder name (`//`); remove it"
                ))
            }
            ".." => return Err(format!("`{name}` leaves the scenario's folder")),
            "." => return Err(format!("`{name}` contains `.` as a folder; remove it")),
            _ if c.starts_with('-') => {
                return Err(format!(
                    "`{name}` has a name starting with `-`, which SUMO could read as an \
                     option; rename it"
                ))
            }
            _ => {}
        }
    }
    if components.len() > MAX_COMPONENTS {
        return Err(format!(
            "`{name}` is nested more than {MAX_COMPONENTS} levels deep; move the file up"
        ));
    }
    if let Some(bad) = name.chars().find(|c| {
        !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '+' | '#' | '@' | '=' | '-' | '/'))
    }) {
        return Err(format!(
            "`{name}` contains {bad:?}; file names may use only letters, digits, `/` between \
             folders and _ . + # @ = -"
        ));
    }
    Ok(())
}
