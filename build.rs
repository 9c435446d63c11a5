//! Build script: modelDescription/modelDescription.xml is the single source of truth of the
//! FMU's interface. It is parsed here and checked against what the Rust side needs (the table
//! `NEEDED` below); the value references, names, causalities, start values, GUID, log
//! categories and default experiment are generated into `$OUT_DIR/model_description.rs`,
//! which `src/fmi/vars.rs` includes. Any inconsistency fails the build with a message that
//! names the variable.
//!
//! Steps (one function each): [`parse`] the XML into [`Description`]; [`check_root`] (FMI
//! version, GUID, model identifier, capabilities, log categories); [`check_variables`]
//! against `NEEDED`, each start value by [`start_value`]; [`check_model_structure`];
//! [`generate`] the Rust source.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt::Write as _;
use std::path::PathBuf;

const XML: &str = "modelDescription/modelDescription.xml";
const MODEL_IDENTIFIER: &str = "FractionalIsolator";

/// What the Rust side needs: (name, Rust identifier, base type, causality, variability).
const NEEDED: &[(&str, &str, &str, &str, &str)] = &[
    ("x1", "X1", "Real", "input", "continuous"),
    ("x2", "X2", "Real", "input", "continuous"),
    ("F1", "F1", "Real", "output", "continuous"),
    ("F2", "F2", "Real", "output", "continuous"),
    ("y", "Y", "Real", "output", "continuous"),
    ("m", "M", "Real", "parameter", "fixed"),
    ("k1", "K1", "Real", "parameter", "fixed"),
    ("k2", "K2", "Real", "parameter", "fixed"),
    ("c1", "C1", "Real", "parameter", "fixed"),
    ("c2", "C2", "Real", "parameter", "fixed"),
    ("alpha1", "Alpha1", "Real", "parameter", "fixed"),
    ("alpha2", "Alpha2", "Real", "parameter", "fixed"),
    ("max_step", "MaxStep", "Real", "parameter", "fixed"),
    ("horizon", "Horizon", "Real", "parameter", "fixed"),
    ("memory", "Memory", "Integer", "parameter", "fixed"),
    ("input_extrapolation", "InputExtrapolation", "Integer", "parameter", "fixed"),
];

/// Capabilities the implementation relies on (attribute, required value).
const CAPABILITIES: &[(&str, &str)] = &[
    ("canHandleVariableCommunicationStepSize", "true"),
    ("canInterpolateInputs", "true"),
    ("maxOutputDerivativeOrder", "2"),
    ("canGetAndSetFMUstate", "true"),
    ("canSerializeFMUstate", "true"),
    ("canBeInstantiatedOnlyOncePerProcess", "false"),
    ("providesDirectionalDerivative", "true"),
    ("canRunAsynchronuously", "false"),
];

/// The largest value reference + 1 for which the lookup of a base type is generated as a
/// table indexed by the value reference (above: a `match`).
const DIRECT_INDEX_MAX: usize = 4096;

/// Log categories the Rust side uses (src/fmi/logger.rs).
const USED_CATEGORIES: &[&str] = &["logEvents", "logStatusError", "logAll"];

type Attrs = HashMap<String, String>;

#[derive(Debug, Clone)]
struct Variable {
    index: usize,
    name: String,
    vr: u32,
    causality: String,
    variability: String,
    initial: Option<String>,
    base_type: String,
    start: Option<String>,
    declared_type: Option<String>,
}

/// What the parser collects from modelDescription.xml.
#[derive(Default)]
struct Description {
    root: Attrs,
    cosim: Option<Attrs>,
    default_exp: Attrs,
    categories: Vec<String>,
    vars: Vec<Variable>,
    enum_items: BTreeMap<String, Vec<(String, i64)>>,
    outputs: Vec<usize>,
    initial_unknowns: Vec<usize>,
    /// name of the SimpleType being read (for its Enumeration items)
    current_type: Option<String>,
}

/// The checked root attributes.
struct Root {
    guid: String,
    model_name: String,
}

fn fail(msg: String) -> ! {
    // cargo shows build-script stderr on failure; the panic message carries the text too.
    eprintln!("error: {XML}: {msg}");
    panic!("{XML}: {msg}");
}

fn attrs(e: &BytesStart) -> Attrs {
    let mut m = HashMap::new();
    for a in e.attributes() {
        let a = a.unwrap_or_else(|err| fail(format!("malformed attribute: {err}")));
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let val = a
            .unescape_value()
            .unwrap_or_else(|err| fail(format!("bad attribute value of {key}: {err}")))
            .into_owned();
        m.insert(key, val);
    }
    m
}

fn main() {
    println!("cargo:rerun-if-changed={XML}");
    println!("cargo:rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let text = std::fs::read_to_string(manifest.join(XML)).unwrap_or_else(|e| fail(format!("cannot read: {e}")));
    let d = parse(&text);
    let root = check_root(&d);
    let (gen_vars, by_name, out_idx) = check_variables(&d);
    check_model_structure(&d, &out_idx);
    let g = generate(&d, &root, &gen_vars, &by_name);
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("model_description.rs");
    std::fs::write(&out, g).unwrap_or_else(|e| fail(format!("cannot write {}: {e}", out.display())));
}

/// Reads the XML into a [`Description`] (elements are recognized by their parent).
fn parse(text: &str) -> Description {
    let mut reader = Reader::from_str(text);
    reader.config_mut().trim_text(true);
    let mut d = Description::default();
    let mut path: Vec<String> = Vec::new();
    loop {
        let ev = reader
            .read_event()
            .unwrap_or_else(|e| fail(format!("XML error at byte {}: {e}", reader.buffer_position())));
        let (e, empty) = match &ev {
            Event::Start(e) => (e.clone(), false),
            Event::Empty(e) => (e.clone(), true),
            Event::End(_) => {
                path.pop();
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let tag = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        d.element(path.last().map(String::as_str).unwrap_or(""), &tag, attrs(&e));
        if !empty {
            path.push(tag);
        }
    }
    d
}

impl Description {
    /// One element `tag` inside `parent`.
    fn element(&mut self, parent: &str, tag: &str, a: Attrs) {
        match (parent, tag) {
            ("", "fmiModelDescription") => self.root = a,
            ("fmiModelDescription", "CoSimulation") => self.cosim = Some(a),
            ("fmiModelDescription", "ModelExchange") => {
                fail("a ModelExchange element is declared, but this FMU implements co-simulation only".into())
            }
            ("fmiModelDescription", "DefaultExperiment") => self.default_exp = a,
            ("LogCategories", "Category") => self.category(&a),
            ("TypeDefinitions", "SimpleType") => self.current_type = a.get("name").cloned(),
            ("Enumeration", "Item") => self.enum_item(&a),
            ("ModelVariables", "ScalarVariable") => self.variable(&a),
            ("ScalarVariable", t @ ("Real" | "Integer" | "Boolean" | "String" | "Enumeration")) => self.type_element(t, &a),
            ("Outputs", "Unknown") | ("InitialUnknowns", "Unknown") => {
                let idx: usize = a
                    .get("index")
                    .and_then(|v| v.parse().ok())
                    .unwrap_or_else(|| fail(format!("ModelStructure/{parent}: Unknown without a valid index")));
                if parent == "Outputs" { self.outputs.push(idx) } else { self.initial_unknowns.push(idx) }
            }
            _ => {}
        }
    }

    fn category(&mut self, a: &Attrs) {
        let n = a.get("name").cloned().unwrap_or_else(|| fail("LogCategories: a Category without name".into()));
        if self.categories.contains(&n) {
            fail(format!("log category {n} is declared twice"));
        }
        if n.contains('%') {
            fail(format!("log category {n} contains '%'"));
        }
        self.categories.push(n);
    }

    fn enum_item(&mut self, a: &Attrs) {
        let t = self.current_type.clone().unwrap_or_default();
        let n = a.get("name").cloned().unwrap_or_default();
        let v: i64 = a
            .get("value")
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| fail(format!("enumeration item {n} of type {t} has no integer value")));
        self.enum_items.entry(t).or_default().push((n, v));
    }

    fn variable(&mut self, a: &Attrs) {
        let name = a
            .get("name")
            .cloned()
            .unwrap_or_else(|| fail(format!("ScalarVariable number {} has no name", self.vars.len() + 1)));
        let vr: u32 = a
            .get("valueReference")
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| fail(format!("variable {name}: missing or invalid valueReference")));
        self.vars.push(Variable {
            index: self.vars.len() + 1,
            name,
            vr,
            causality: a.get("causality").cloned().unwrap_or_else(|| "local".into()),
            variability: a.get("variability").cloned().unwrap_or_else(|| "continuous".into()),
            initial: a.get("initial").cloned(),
            base_type: String::new(),
            start: None,
            declared_type: None,
        });
    }

    /// The type element (Real, Integer, ...) of the last ScalarVariable.
    fn type_element(&mut self, t: &str, a: &Attrs) {
        let v = self.vars.last_mut().unwrap();
        if !v.base_type.is_empty() {
            fail(format!("variable {}: more than one type element", v.name));
        }
        v.base_type = t.to_string();
        v.start = a.get("start").cloned();
        v.declared_type = a.get("declaredType").cloned();
    }
}

/// FMI version, GUID, model name and identifier, capabilities, used log categories.
fn check_root(d: &Description) -> Root {
    if d.root.get("fmiVersion").map(String::as_str) != Some("2.0") {
        fail("fmiVersion must be \"2.0\"".into());
    }
    let guid = d.root.get("guid").cloned().unwrap_or_else(|| fail("fmiModelDescription has no guid".into()));
    if guid.is_empty() || guid.contains('"') || guid.contains('\\') {
        fail(format!("guid {guid:?} is empty or contains quote/backslash"));
    }
    let model_name = d.root.get("modelName").cloned().unwrap_or_else(|| fail("no modelName".into()));
    let cosim = d.cosim.as_ref().unwrap_or_else(|| fail("no CoSimulation element".into()));
    match cosim.get("modelIdentifier") {
        Some(id) if id == MODEL_IDENTIFIER => {}
        other => fail(format!("CoSimulation modelIdentifier is {other:?}, must be {MODEL_IDENTIFIER}")),
    }
    for (cap, want) in CAPABILITIES {
        let got = cosim.get(*cap).map(String::as_str).unwrap_or(if *want == "0" { "0" } else { "false" });
        if got != *want {
            fail(format!("CoSimulation capability {cap} is {got}, the implementation needs {want}"));
        }
    }
    for c in USED_CATEGORIES {
        if !d.categories.iter().any(|x| x == c) {
            fail(format!("log category {c} is used by the Rust side but not declared in LogCategories"));
        }
    }
    Root { guid, model_name }
}

/// Every declared variable against `NEEDED` (and the reverse); returns the generated
/// `VarInfo` lines, the variables by name and the ModelVariables indices of the outputs.
fn check_variables(d: &Description) -> (String, HashMap<&str, &Variable>, Vec<usize>) {
    let mut by_name: HashMap<&str, &Variable> = HashMap::new();
    let mut vrs: HashSet<u32> = HashSet::new();
    for v in &d.vars {
        if v.base_type.is_empty() {
            fail(format!("variable {}: no type element (Real/Integer/Boolean/String/Enumeration)", v.name));
        }
        if by_name.insert(&v.name, v).is_some() {
            fail(format!("variable {} is declared twice", v.name));
        }
        if !vrs.insert(v.vr) {
            fail(format!("variable {}: valueReference {} is used by another variable", v.name, v.vr));
        }
        if !NEEDED.iter().any(|n| n.0 == v.name) {
            fail(format!("variable {} has no counterpart on the Rust side (add it to build.rs NEEDED and src/fmi)", v.name));
        }
    }
    let mut gen_vars = String::new();
    let mut out_idx = Vec::new();
    for (name, ident, ty, caus, var) in NEEDED {
        let v = by_name
            .get(name)
            .unwrap_or_else(|| fail(format!("variable {name} is needed by the Rust side but missing")));
        if v.base_type != *ty {
            fail(format!("variable {name}: type is {}, the Rust side needs {ty}", v.base_type));
        }
        if v.causality != *caus {
            fail(format!("variable {name}: causality is {}, the Rust side needs {caus}", v.causality));
        }
        if v.variability != *var {
            fail(format!("variable {name}: variability is {}, the Rust side needs {var}", v.variability));
        }
        if *caus == "output" {
            out_idx.push(v.index);
        }
        let start = start_value(v, ty, caus, &d.enum_items);
        let bt = if *ty == "Enumeration" { "Integer" } else { ty };
        let c = match *caus { "input" => "Input", "output" => "Output", _ => "Parameter" };
        let va = match *var { "continuous" => "Continuous", _ => "Fixed" };
        writeln!(
            gen_vars,
            "    VarInfo {{ var: Var::{ident}, name: {name:?}, vr: {}, index: {}, base: BaseType::{bt}, causality: Causality::{c}, variability: Variability::{va}, start: {start} }},",
            v.vr, v.index
        )
        .unwrap();
    }
    (gen_vars, by_name, out_idx)
}

/// The `start` field of a variable's `VarInfo`: outputs (initial = calculated) have none;
/// inputs and parameters need one, finite for Real, an item of the declared type for
/// Enumeration.
fn start_value(v: &Variable, ty: &str, caus: &str, enum_items: &BTreeMap<String, Vec<(String, i64)>>) -> String {
    let name = &v.name;
    if caus == "output" {
        if v.start.is_some() {
            fail(format!("variable {name}: an output with initial=calculated must not have a start value"));
        }
        if v.initial.as_deref().unwrap_or("calculated") != "calculated" {
            fail(format!("variable {name}: outputs must have initial=calculated"));
        }
        return "None".to_string();
    }
    let s = v.start.as_deref().unwrap_or_else(|| fail(format!("variable {name}: an {caus} needs a start value")));
    match ty {
        "Real" => {
            let x: f64 = s.trim().parse().unwrap_or_else(|_| fail(format!("variable {name}: start {s:?} is not a number")));
            if !x.is_finite() {
                fail(format!("variable {name}: start {s} is not finite"));
            }
            format!("Some(Start::Real({x:?}))")
        }
        "Integer" | "Enumeration" => {
            let x: i32 = s.trim().parse().unwrap_or_else(|_| fail(format!("variable {name}: start {s:?} is not an integer")));
            if ty == "Enumeration" {
                let dt = v.declared_type.clone().unwrap_or_else(|| fail(format!("variable {name}: Enumeration without declaredType")));
                let items = enum_items.get(&dt).unwrap_or_else(|| fail(format!("variable {name}: declaredType {dt} is not defined")));
                if !items.iter().any(|(_, val)| *val == x as i64) {
                    fail(format!("variable {name}: start {x} is not an item of {dt}"));
                }
            }
            format!("Some(Start::Integer({x}))")
        }
        _ => fail(format!("variable {name}: type {ty} is not supported by the Rust side")),
    }
}

/// ModelStructure: Outputs and InitialUnknowns list exactly the outputs.
fn check_model_structure(d: &Description, out_idx: &[usize]) {
    let mut out_idx = out_idx.to_vec();
    out_idx.sort();
    let mut o = d.outputs.clone();
    o.sort();
    if o != out_idx {
        fail(format!("ModelStructure/Outputs lists indices {o:?}, but the outputs are at {out_idx:?}"));
    }
    let mut iu = d.initial_unknowns.clone();
    iu.sort();
    if iu != out_idx {
        fail(format!("ModelStructure/InitialUnknowns lists {iu:?}, expected the outputs {out_idx:?}"));
    }
}

/// A DefaultExperiment attribute as Rust source (`Some(x)` / `None`).
fn default_experiment(d: &Description, k: &str) -> String {
    match d.default_exp.get(k) {
        Some(s) => {
            let x: f64 = s.parse().unwrap_or_else(|_| fail(format!("DefaultExperiment {k}={s:?} is not a number")));
            format!("Some({x:?})")
        }
        None => "None".into(),
    }
}

/// The Rust source of `$OUT_DIR/model_description.rs`.
fn generate(d: &Description, root: &Root, gen_vars: &str, by_name: &HashMap<&str, &Variable>) -> String {
    let (guid, model_name, categories) = (&root.guid, &root.model_name, &d.categories);
    let mut g = String::new();
    writeln!(g, "// Generated by build.rs from {XML}. Do not edit.").unwrap();
    writeln!(g, "/// The GUID of modelDescription.xml; fmi2Instantiate rejects any other.").unwrap();
    writeln!(g, "pub const GUID: &str = {guid:?};").unwrap();
    writeln!(g, "/// modelIdentifier (name of the shared library).").unwrap();
    writeln!(g, "pub const MODEL_IDENTIFIER: &str = {MODEL_IDENTIFIER:?};").unwrap();
    writeln!(g, "/// modelName.").unwrap();
    writeln!(g, "pub const MODEL_NAME: &str = {model_name:?};").unwrap();
    writeln!(g, "/// LogCategories, in declaration order.").unwrap();
    writeln!(g, "pub const LOG_CATEGORIES: &[&str] = &{categories:?};").unwrap();
    writeln!(g, "/// DefaultExperiment startTime, stopTime, stepSize.").unwrap();
    writeln!(g, "pub const DEFAULT_START_TIME: Option<f64> = {};", default_experiment(d, "startTime")).unwrap();
    writeln!(g, "pub const DEFAULT_STOP_TIME: Option<f64> = {};", default_experiment(d, "stopTime")).unwrap();
    writeln!(g, "pub const DEFAULT_STEP_SIZE: Option<f64> = {};", default_experiment(d, "stepSize")).unwrap();
    writeln!(g, "/// The model variables the Rust side implements.").unwrap();
    writeln!(g, "#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]").unwrap();
    writeln!(g, "pub enum Var {{").unwrap();
    for (name, ident, ..) in NEEDED {
        writeln!(g, "    /// `{name}`").unwrap();
        writeln!(g, "    {ident},").unwrap();
    }
    writeln!(g, "}}").unwrap();
    writeln!(g, "/// All variables, in the order of NEEDED in build.rs.").unwrap();
    writeln!(g, "pub const VARIABLES: &[VarInfo] = &[").unwrap();
    g.push_str(gen_vars);
    writeln!(g, "];").unwrap();
    for bt in ["Real", "Integer"] {
        // (value reference, index in VARIABLES) of the variables of this base type
        let of_type: Vec<(u32, usize)> = NEEDED
            .iter()
            .enumerate()
            .filter(|(_, (_, _, ty, ..))| (if *ty == "Enumeration" { "Integer" } else { ty }) == bt)
            .map(|(i, (name, ..))| (by_name[name].vr, i))
            .collect();
        let lower = bt.to_lowercase();
        let table = format!("{}_BY_VR", bt.to_uppercase());
        let len = of_type.iter().map(|&(vr, _)| vr as usize + 1).max().unwrap_or(0);
        writeln!(g, "/// The variable of base type {bt} (Enumeration counts as Integer) with this value reference.").unwrap();
        if len <= DIRECT_INDEX_MAX {
            // a direct index: one bounds check and one load per value reference
            writeln!(g, "#[inline]").unwrap();
            writeln!(g, "pub fn {lower}_var(vr: u32) -> Option<&'static VarInfo> {{").unwrap();
            writeln!(g, "    match {table}.get(vr as usize) {{ Some(v) => *v, None => None }}").unwrap();
            writeln!(g, "}}").unwrap();
            writeln!(g, "/// [`{lower}_var`] as a table indexed by the value reference.").unwrap();
            writeln!(g, "static {table}: [Option<&VarInfo>; {len}] = [").unwrap();
            for vr in 0..len as u32 {
                match of_type.iter().find(|&&(v, _)| v == vr) {
                    Some((_, i)) => writeln!(g, "    Some(&VARIABLES[{i}]),").unwrap(),
                    None => writeln!(g, "    None,").unwrap(),
                }
            }
            writeln!(g, "];").unwrap();
        } else {
            // value references too sparse for a table
            writeln!(g, "pub fn {lower}_var(vr: u32) -> Option<&'static VarInfo> {{").unwrap();
            writeln!(g, "    match vr {{").unwrap();
            for (vr, i) in &of_type {
                writeln!(g, "        {vr} => Some(&VARIABLES[{i}]),").unwrap();
            }
            writeln!(g, "        _ => None,").unwrap();
            writeln!(g, "    }}").unwrap();
            writeln!(g, "}}").unwrap();
        }
    }
    writeln!(g, "impl Var {{").unwrap();
    writeln!(g, "    /// Metadata of this variable.").unwrap();
    writeln!(g, "    pub const fn info(self) -> &'static VarInfo {{ &VARIABLES[self as usize] }}").unwrap();
    writeln!(g, "}}").unwrap();
    g
}
