//! The allowlist walk shared by the route-file, net-file and additional-file checkers.
//!
//! A [`Schema`] lists, per file kind, every element that may appear, under which parents, and
//! with which attributes. Anything not listed is refused: SUMO keeps adding features, some of
//! which read or write files (devices, detectors, includes), and an allowlist refuses a new one
//! by default where a blocklist would let it through.

use std::fmt;

use roxmltree::{Document, Node, NodeType, ParsingOptions};

/// Which kind of user file was checked (named in every [`InputRejected`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A SUMO route file (`.rou.xml`, root element `<routes>`).
    Routes,
    /// A SUMO network (`.net.xml`, root element `<net>`, as netconvert writes it).
    Net,
    /// A SUMO configuration (`.sumocfg`, root element `<configuration>`).
    Config,
    /// A SUMO additional file (`.add.xml`, root element `<additional>`).
    Additional,
}

impl fmt::Display for FileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Routes => "route file",
            Self::Net => "net file",
            Self::Config => "configuration",
            Self::Additional => "additional file",
        })
    }
}

/// A user's SUMO file was refused: it contains something outside the allowlist.
///
/// Names the file kind, the 1-based line, the element, the attribute or `<param>` key when
/// one is at fault, and why; its `Display` is one sentence meant for the user who sent the
/// file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct InputRejected {
    /// The kind of file that was checked.
    pub kind: FileKind,
    /// 1-based line of the offending element or attribute (of the parse error for malformed
    /// XML).
    pub line: u32,
    /// The offending element's name, or `None` when the document as a whole is refused
    /// (malformed XML, a DOCTYPE).
    pub element: Option<String>,
    /// The offending attribute, when one is at fault.
    pub attribute: Option<String>,
    /// The key of the offending `<param>`, when a param is at fault.
    pub param_key: Option<String>,
    /// Why it was refused, phrased so that the user knows what to change.
    pub reason: String,
}

impl fmt::Display for InputRejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}, line {}: ", self.kind, self.line)?;
        match (&self.element, &self.attribute, &self.param_key) {
            (Some(el), Some(attr), Some(key)) => {
                write!(f, "attribute \"{attr}\" of <{el} key=\"{key}\"> is refused")?
            }
            (Some(el), None, Some(key)) => write!(f, "<{el} key=\"{key}\"> is refused")?,
            (Some(el), Some(attr), None) => write!(f, "attribute \"{attr}\" of <{el}> is refused")?,
            (Some(el), None, None) => write!(f, "element <{el}> is refused")?,
            (None, _, _) => f.write_str("the file is refused")?,
        }
        write!(f, ": {}", self.reason)?;
        if !self.reason.ends_with('.') {
            f.write_str(".")?;
        }
        Ok(())
    }
}

/// One element the schema accepts.
pub(crate) struct Element {
    /// Local name (SUMO files use no namespace).
    pub name: &'static str,
    /// Elements it may appear directly in; empty for the root.
    pub parents: &'static [&'static str],
    /// Attributes it may carry.
    pub attrs: &'static [&'static str],
}

/// An attribute whose value must have a special form instead of the generic "not a path"
/// check (e.g. `emissionClass="HBEFA3/PC_G_EU4"`, which contains a slash but names a table).
pub(crate) struct ValueForm {
    /// The attribute name.
    pub attr: &'static str,
    /// Whether a value has the accepted form.
    pub accepts: fn(&str) -> bool,
    /// What an accepted value looks like (for the message).
    pub expected: &'static str,
}

/// The allowlist of one file kind.
pub(crate) struct Schema {
    pub kind: FileKind,
    pub root: &'static str,
    pub elements: &'static [Element],
    /// Elements SUMO knows that are refused with a specific reason (rather than "unknown").
    pub refused: &'static [(&'static str, &'static str)],
    /// Free-text attributes that SUMO only displays (e.g. a street `name`): not path-checked.
    pub free_text: &'static [&'static str],
    /// Attributes with a specific value form.
    pub value_forms: &'static [ValueForm],
}

pub(crate) const XSI: &str = "http://www.w3.org/2001/XMLSchema-instance";

/// Longest `<param>` key accepted; SUMO's own keys are far shorter, and a bound keeps
/// messages readable.
const MAX_PARAM_KEY_LEN: usize = 100;

impl Schema {
    fn element(&self, name: &str) -> Option<&Element> {
        self.elements.iter().find(|e| e.name == name)
    }

    /// Checks `xml` against this allowlist.
    pub(crate) fn check(&self, xml: &str) -> Result<(), InputRejected> {
        self.check_doc(&parse(self.kind, xml)?)
    }

    /// Checks a document [`parse`] returned, for checkers that read it again afterwards.
    pub(crate) fn check_doc(&self, doc: &Document) -> Result<(), InputRejected> {
        let walk = Walk { schema: self, doc };
        let root = doc.root_element();
        for node in doc.root().children() {
            walk.check_misc(node)?;
        }
        walk.check_element(root, None)
    }
}

/// Parses a user's file of the given kind, refusing DOCTYPE/ENTITY declarations; malformed
/// XML is reported with the 1-based line of the parse error.
pub(crate) fn parse(kind: FileKind, xml: &str) -> Result<Document<'_>, InputRejected> {
    // roxmltree refuses a DOCTYPE (and so any ENTITY declaration, internal or external)
    // unless allow_dtd is set; it is spelled out here so that a change of default cannot
    // let entity expansion or external entities in.
    let options = ParsingOptions {
        allow_dtd: false,
        ..ParsingOptions::default()
    };
    Document::parse_with_options(xml, options).map_err(|e| {
        let mut line = e.pos().row;
        let reason = match e {
            roxmltree::Error::DtdDetected => {
                // roxmltree reports the start of the prolog; the user wants the DOCTYPE.
                if let Some(at) = xml.find("<!DOCTYPE") {
                    line = 1 + xml[..at].matches('\n').count() as u32;
                }
                "document type declarations (<!DOCTYPE>, <!ENTITY>) are not accepted; \
                 remove the DOCTYPE"
                    .to_string()
            }
            other => format!("it is not well-formed XML ({other})"),
        };
        InputRejected {
            kind,
            line,
            element: None,
            attribute: None,
            param_key: None,
            reason,
        }
    })
}

/// Non-element nodes: comments and whitespace are fine; processing instructions and text
/// content are not part of any SUMO file (`root` names the element text outside any other
/// would belong to).
pub(crate) fn check_misc(
    kind: FileKind,
    doc: &Document,
    root: &str,
    node: Node,
) -> Result<(), InputRejected> {
    let refuse = |element: Option<&str>, reason: String| InputRejected {
        kind,
        line: doc.text_pos_at(node.range().start).row,
        element: element.map(str::to_string),
        attribute: None,
        param_key: None,
        reason,
    };
    match node.node_type() {
        NodeType::Comment | NodeType::Element | NodeType::Root => Ok(()),
        NodeType::Text => {
            let text = node.text().unwrap_or("");
            if text.trim().is_empty() {
                Ok(())
            } else {
                let parent = node.parent_element().map(|p| p.tag_name().name());
                Err(refuse(
                    Some(parent.unwrap_or(root)),
                    "SUMO files carry their data in attributes, not in text; remove the text"
                        .to_string(),
                ))
            }
        }
        NodeType::PI => {
            let target = node.pi().map(|p| p.target).unwrap_or("?");
            Err(refuse(
                None,
                format!("processing instructions (<?{target} ...?>) are not accepted; remove it"),
            ))
        }
    }
}

struct Walk<'s, 'd, 'i> {
    schema: &'s Schema,
    doc: &'d Document<'i>,
}

impl Walk<'_, '_, '_> {
    fn line(&self, pos: usize) -> u32 {
        self.doc.text_pos_at(pos).row
    }

    fn reject(
        &self,
        pos: usize,
        element: &str,
        attribute: Option<&str>,
        param_key: Option<&str>,
        reason: String,
    ) -> InputRejected {
        InputRejected {
            kind: self.schema.kind,
            line: self.line(pos),
            element: Some(element.to_string()),
            attribute: attribute.map(str::to_string),
            param_key: param_key.map(str::to_string),
            reason,
        }
    }

    /// An element refused as a whole (no attribute or param at fault).
    fn refuse_element(&self, pos: usize, element: &str, reason: String) -> InputRejected {
        self.reject(pos, element, None, None, reason)
    }

    /// An attribute refused.
    fn refuse_attribute(
        &self,
        pos: usize,
        element: &str,
        attribute: &str,
        reason: String,
    ) -> InputRejected {
        self.reject(pos, element, Some(attribute), None, reason)
    }

    fn check_misc(&self, node: Node) -> Result<(), InputRejected> {
        check_misc(self.schema.kind, self.doc, self.schema.root, node)
    }

    fn check_element(&self, node: Node, parent: Option<&str>) -> Result<(), InputRejected> {
        let pos = node.range().start;
        let tag = node.tag_name();
        let name = tag.name();
        if let Some(ns) = tag.namespace() {
            // Catches xi:include (XInclude) and anything else from another vocabulary.
            return Err(self.refuse_element(
                pos,
                name,
                format!(
                    "elements from the XML namespace \"{ns}\" are not part of a SUMO {}; \
                     remove it",
                    self.schema.kind
                ),
            ));
        }
        if parent.is_none() && name != self.schema.root {
            return Err(self.refuse_element(
                pos,
                name,
                format!(
                    "a {} must have <{}> as its root element",
                    self.schema.kind, self.schema.root
                ),
            ));
        }
        if let Some((_, why)) = self.schema.refused.iter().find(|(n, _)| *n == name) {
            return Err(self.reject(pos, name, None, None, why.to_string()));
        }
        let Some(rule) = self.schema.element(name) else {
            return Err(self.refuse_element(
                pos,
                name,
                format!(
                    "it is not one of the elements lcsim accepts in a {}; remove it",
                    self.schema.kind
                ),
            ));
        };
        match parent {
            Some(p) if !rule.parents.contains(&p) => {
                let allowed: Vec<String> = rule.parents.iter().map(|p| format!("<{p}>")).collect();
                return Err(self.refuse_element(
                    pos,
                    name,
                    format!(
                        "it is accepted only directly inside {}, not inside <{p}>",
                        allowed.join(", ")
                    ),
                ));
            }
            _ => {}
        }
        // A param's key says more about what it is for than its value: check it first.
        if name == "param" {
            self.check_param(node, parent.unwrap_or(""))?;
        }
        self.check_attributes(node, rule, parent.is_none())?;
        for child in node.children() {
            if child.is_element() {
                self.check_element(child, Some(name))?;
            } else {
                self.check_misc(child)?;
            }
        }
        Ok(())
    }

    fn check_attributes(
        &self,
        node: Node,
        rule: &Element,
        is_root: bool,
    ) -> Result<(), InputRejected> {
        let el = rule.name;
        // Name the param in messages about its value.
        let key = if el == "param" {
            node.attribute("key")
        } else {
            None
        };
        for attr in node.attributes() {
            let pos = attr.range().start;
            let (name, value) = (attr.name(), attr.value());
            match attr.namespace() {
                Some(XSI) if is_root && name == "noNamespaceSchemaLocation" => {
                    if !is_sumo_schema_url(value) {
                        return Err(self.reject(
                            pos,
                            el,
                            Some("xsi:noNamespaceSchemaLocation"),
                            None,
                            format!(
                                "\"{value}\" is not one of SUMO's own schemas; use \
                                 http://sumo.dlr.de/xsd/<name>.xsd as netconvert writes it, \
                                 or remove the attribute"
                            ),
                        ));
                    }
                    continue;
                }
                Some(ns) => {
                    return Err(self.refuse_attribute(
                        pos,
                        el,
                        name,
                        format!(
                            "attributes from the XML namespace \"{ns}\" are not accepted; \
                             remove it"
                        ),
                    ))
                }
                None => {}
            }
            if !rule.attrs.contains(&name) {
                return Err(self.refuse_attribute(
                    pos,
                    el,
                    name,
                    format!(
                        "it is not one of the attributes lcsim accepts on <{el}> in a {}; \
                         remove it",
                        self.schema.kind
                    ),
                ));
            }
            if let Some(form) = self.schema.value_forms.iter().find(|f| f.attr == name) {
                if !(form.accepts)(value) {
                    return Err(self.refuse_attribute(
                        pos,
                        el,
                        name,
                        format!("\"{value}\" is not {}", form.expected),
                    ));
                }
            } else if !self.schema.free_text.contains(&name) && looks_like_path(value) {
                return Err(self.reject(
                    pos,
                    el,
                    Some(name),
                    key,
                    format!(
                        "its value \"{value}\" looks like a file path, and no attribute of a \
                         user's {} may name a file",
                        self.schema.kind
                    ),
                ));
            }
        }
        Ok(())
    }

    /// `<param key=.. value=..>`: generic key/value pairs, some of which SUMO interprets.
    /// The interpreted keys that matter here configure devices (`has.<dev>.device`,
    /// `device.<dev>.<option>`), and devices write output files (SSM, FCD, tripinfo,
    /// emissions, battery ...); those are refused. Other keys are accepted only when they
    /// are plain identifiers that do not read like a file setting and their value does not
    /// look like a path (checked with the attributes).
    fn check_param(&self, node: Node, parent: &str) -> Result<(), InputRejected> {
        let pos = node.range().start;
        let Some(key) = node.attribute("key") else {
            return Err(self.reject(
                pos,
                "param",
                Some("key"),
                None,
                "a <param> needs a key".to_string(),
            ));
        };
        if node.attribute("value").is_none() {
            return Err(self.reject(
                pos,
                "param",
                None,
                Some(key),
                "a <param> needs a value".to_string(),
            ));
        }
        let lower = key.to_ascii_lowercase();
        let why = if lower.starts_with("has.") || lower.starts_with("device.") {
            Some(format!(
                "keys starting with \"has.\" or \"device.\" equip vehicles with SUMO devices, \
                 which write output files; lcsim records what a run needs itself, so remove \
                 this <param> from <{parent}>"
            ))
        } else if key.is_empty()
            || key.len() > MAX_PARAM_KEY_LEN
            || !key
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ':'))
        {
            Some(format!(
                "a <param> key must be 1 to {MAX_PARAM_KEY_LEN} letters, digits, '_', '-', \
                 '.' or ':'"
            ))
        } else if key.split(['.', ':', '-', '_']).any(names_a_file_setting) {
            Some(format!(
                "keys naming a file, output, directory or path setting could make SUMO read \
                 or write files; remove this <param> from <{parent}>"
            ))
        } else {
            None
        };
        match why {
            Some(reason) => Err(self.reject(pos, "param", None, Some(key), reason)),
            None => Ok(()),
        }
    }
}

/// One component of a `<param>` key (split at `.`, `:`, `-`, `_` and camel-case humps) that
/// reads like a file setting. SUMO spells its own `file`, `output`, `...-output`, `prefix`,
/// `dir`; `file` alone is the actuated traffic light's detector-output key. A heuristic on
/// top of the device prefixes, so it errs towards refusing (`outputRate` is refused too).
fn names_a_file_setting(part: &str) -> bool {
    camel_words(part).any(|w| {
        let w = w.to_ascii_lowercase();
        matches!(
            w.as_str(),
            "file" | "files" | "filename" | "dir" | "directory" | "path" | "prefix" | "suffix"
        ) || w.contains("output")
            || (w.ends_with("file") && w != "profile")
    })
}

/// Splits `speedProfile` into `speed`, `Profile`.
fn camel_words(s: &str) -> impl Iterator<Item = &str> {
    let mut starts = vec![0];
    let b = s.as_bytes();
    for i in 1..b.len() {
        if b[i].is_ascii_uppercase() && b[i - 1].is_ascii_lowercase() {
            starts.push(i);
        }
    }
    let mut ends: Vec<usize> = starts[1..].to_vec();
    ends.push(s.len());
    starts.into_iter().zip(ends).map(move |(a, z)| &s[a..z])
}

/// Extensions of files SUMO reads or writes (and of databases next to it): a value ending in
/// one names a file even without a directory.
const FILE_EXTENSIONS: &[&str] = &[
    "xml", "gz", "csv", "txt", "out", "log", "db", "sqlite", "sqlite3", "json", "sumocfg",
    "netccfg", "cfg", "dat", "parquet", "bin", "so", "py", "sh",
];

/// Whether an attribute value looks like it names a file: it has a directory separator, a home
/// or drive prefix, a URL scheme, or ends in a known file extension. No attribute the
/// allowlists accept expects a file, so a false positive only asks the user to rename an id.
pub(crate) fn looks_like_path(value: &str) -> bool {
    let v = value.trim();
    if v.contains(['/', '\\', '\0']) || v.starts_with('~') || v.contains("://") {
        return true;
    }
    if v.len() > 2 && v.as_bytes()[1] == b':' && v.as_bytes()[0].is_ascii_alphabetic() {
        // "C:file" and the like; SUMO values are never a single letter followed by ':'.
        return true;
    }
    match v.rsplit_once('.') {
        Some((stem, ext)) if !stem.is_empty() => FILE_EXTENSIONS
            .iter()
            .any(|known| ext.eq_ignore_ascii_case(known)),
        _ => false,
    }
}

/// `xsi:noNamespaceSchemaLocation` as SUMO's tools write it: one of SUMO's own schemas, which
/// SUMO resolves to its local copy under `SUMO_HOME/data/xsd`.
pub(crate) fn is_sumo_schema_url(v: &str) -> bool {
    let rest = v
        .strip_prefix("http://sumo.dlr.de/xsd/")
        .or_else(|| v.strip_prefix("https://sumo.dlr.de/xsd/"));
    match rest.and_then(|r| r.strip_suffix(".xsd")) {
        Some(name) => {
            !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_like_values() {
        for v in [
            "/tmp/x",
            "out/ssm.xml",
            "..\\x",
            "~/x",
            "ssm.xml",
            "lcsim.sqlite",
            "C:x",
            "file://x",
        ] {
            assert!(looks_like_path(v), "{v}");
        }
        for v in [
            "e0 e1 e2",
            "33.33",
            "-200.00,5.25 1800.00,5.25",
            ":n1_0",
            "best",
            "1,0,0",
            "+proj=utm +zone=32 +ellps=WGS84 +datum=WGS84 +units=m +no_defs",
            "3.5",
            ".5",
            "-12345#0",
        ] {
            assert!(!looks_like_path(v), "{v}");
        }
    }

    #[test]
    fn file_setting_keys() {
        for k in [
            "file",
            "File",
            "output",
            "outputDir",
            "tripinfoOutput",
            "prefix",
            "path",
            "logfile",
        ] {
            assert!(names_a_file_setting(k), "{k}");
        }
        for k in [
            "origId",
            "lcsim",
            "role",
            "speed",
            "junctionModel",
            "speedProfile",
        ] {
            assert!(!names_a_file_setting(k), "{k}");
        }
    }

    #[test]
    fn schema_urls() {
        assert!(is_sumo_schema_url("http://sumo.dlr.de/xsd/net_file.xsd"));
        assert!(is_sumo_schema_url(
            "https://sumo.dlr.de/xsd/routes_file.xsd"
        ));
        assert!(!is_sumo_schema_url("http://evil.example/xsd/net_file.xsd"));
        assert!(!is_sumo_schema_url("http://sumo.dlr.de/xsd/../x.xsd"));
        assert!(!is_sumo_schema_url("/usr/share/sumo/data/xsd/net_file.xsd"));
    }
}
