//! `modelDescription.xml` (FMI 2.0 co-simulation) written from a [`ModelDescription`].
//!
//! The output is deterministic (no generation date, fixed attribute order, two-space
//! indentation), so the checked-in copies in `modelDescription/` can be compared byte
//! for byte with a fresh build.
//!
//! Reals are written with Rust's shortest round-trip formatting ([`format_real`]):
//! `0.001`, `1e-7`, `0.119`, `250.0`; every such string is a valid `xs:double` and
//! parses back to the very same `f64`.

use std::collections::HashSet;

use fmi_layer::{BaseType, Causality, Dependency, ModelDescription, VarKind};
use quick_xml::Writer;
use quick_xml::events::attributes::Attribute;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

/// Names of the `<BaseUnit>` exponent attributes, in [`fmi_layer::BaseUnit::exponents`] order.
pub const BASE_UNIT_EXPONENTS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

/// Formats a finite real as the shortest string that parses back to the same `f64`.
///
/// This is Rust's `{:?}` formatting (`1.0`, `0.001`, `1e-7`, `1e20`), which is always a
/// valid `xs:double` lexical form. Non-finite values are refused: an FMI start, min or
/// max must be a number (leave `min`/`max` as `None` for "unbounded").
pub fn format_real(x: f64) -> Result<String, String> {
    if x.is_finite() {
        Ok(format!("{x:?}"))
    } else {
        Err(format!("non-finite real {x} cannot be written"))
    }
}

/// Escapes text for use inside a double-quoted XML attribute value.
///
/// Besides the five markup characters, tab, newline and carriage return are written as
/// character references so that attribute-value normalization does not turn them into
/// spaces when the file is read back.
pub fn escape_attribute(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' => out.push_str("&#9;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            c => out.push(c),
        }
    }
    out
}

/// Checks the parts of a description that FMI 2.0 requires and that the writer relies on:
/// unique names, value references unique per base type, declared units, finite reals,
/// dependency indices in range, and `<Outputs>` listing exactly the outputs, in order.
pub fn validate(md: &ModelDescription) -> Result<(), String> {
    let n = md.variables.len();
    let mut names = HashSet::new();
    let mut vrs = HashSet::new();
    let units: HashSet<&str> = md.units.iter().map(|u| u.name.as_str()).collect();
    if units.len() != md.units.len() {
        return Err("duplicate unit name in UnitDefinitions".into());
    }
    for v in &md.variables {
        if !names.insert(v.name.as_str()) {
            return Err(format!("duplicate variable name {:?}", v.name));
        }
        if !vrs.insert((v.kind.base_type(), v.value_reference)) {
            return Err(format!(
                "variable {:?}: value reference {} is already used by another {:?} variable",
                v.name,
                v.value_reference,
                v.kind.base_type()
            ));
        }
        if let VarKind::Real {
            start,
            unit,
            min,
            max,
        } = &v.kind
        {
            validate_unit(&v.name, unit.as_ref(), &units)?;
            for (what, x) in [("start", start), ("min", min), ("max", max)] {
                if let Some(x) = x {
                    format_real(*x).map_err(|e| format!("variable {:?}: {what}: {e}", v.name))?;
                }
            }
        }
    }
    for u in &md.units {
        if let Some(b) = &u.base_unit {
            format_real(b.factor).map_err(|e| format!("unit {:?}: factor: {e}", u.name))?;
        }
    }
    let check_dep = |list: &str, d: &Dependency| -> Result<(), String> {
        if d.variable >= n {
            return Err(format!(
                "{list}: variable index {} out of range (0..{n})",
                d.variable
            ));
        }
        for &j in d.depends_on.iter().flatten() {
            if j >= n {
                return Err(format!(
                    "{list}: {:?} depends on index {j}, out of range (0..{n})",
                    md.variables[d.variable].name
                ));
            }
        }
        Ok(())
    };
    for d in &md.outputs {
        check_dep("Outputs", d)?;
    }
    for d in &md.initial_unknowns {
        check_dep("InitialUnknowns", d)?;
    }
    let declared: Vec<usize> = md
        .variables
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, _)| i)
        .collect();
    let listed: Vec<usize> = md.outputs.iter().map(|d| d.variable).collect();
    if declared != listed {
        return Err(format!(
            "ModelStructure/Outputs must list every output variable once, in variable order: \
             outputs are at indices {declared:?}, Outputs lists {listed:?}"
        ));
    }
    validate_default_experiment(md)
}

/// Writes `modelDescription.xml` for `md` (after [`validate`]): the one writer
/// (`write_document`) with FMI 2.0's `Parts`.
pub fn model_description_xml(md: &ModelDescription) -> Result<String, String> {
    validate(md)?;
    let c = md.capabilities;
    let interfaces = vec![Node::new(
        "CoSimulation",
        vec![
            ("modelIdentifier", md.model_identifier.clone()),
            (
                "canHandleVariableCommunicationStepSize",
                c.can_handle_variable_communication_step_size.to_string(),
            ),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                c.can_be_instantiated_only_once_per_process.to_string(),
            ),
            (
                "canGetAndSetFMUstate",
                c.can_get_and_set_fmu_state.to_string(),
            ),
            (
                "canSerializeFMUstate",
                c.can_serialize_fmu_state.to_string(),
            ),
            // the FMI layer never calls allocateMemory/freeMemory, for any model
            (
                "canNotUseMemoryManagementFunctions",
                fmi_layer::CAN_NOT_USE_MEMORY_MANAGEMENT_FUNCTIONS.to_string(),
            ),
        ],
    )];
    let mut variables = Vec::with_capacity(md.variables.len());
    for (i, v) in md.variables.iter().enumerate() {
        let mut a = vec![
            ("name", v.name.clone()),
            ("valueReference", v.value_reference.to_string()),
        ];
        if !v.description.is_empty() {
            a.push(("description", v.description.clone()));
        }
        a.push(("causality", v.causality.as_str().to_string()));
        a.push(("variability", v.variability.as_str().to_string()));
        if let Some(init) = v.initial {
            a.push(("initial", init.as_str().to_string()));
        }
        let (tag, attrs) = typed_element(&v.kind)?;
        let mut sv = Node::new("ScalarVariable", a).with(vec![Node::new(tag, attrs)]);
        sv.comment = Some(format!(" index {} ", i + 1));
        variables.push(sv);
    }
    let mut structure = Vec::new();
    for (tag, list) in [
        ("Outputs", &md.outputs),
        ("InitialUnknowns", &md.initial_unknowns),
    ] {
        if list.is_empty() {
            continue;
        }
        let unknowns = list.iter().map(|d| {
            let mut a = vec![("index", (d.variable + 1).to_string())];
            if let Some(deps) = &d.depends_on {
                let joined: Vec<String> = deps.iter().map(|j| (j + 1).to_string()).collect();
                a.push(("dependencies", joined.join(" ")));
            }
            Node::new("Unknown", a)
        });
        structure.push(Node::new(tag, vec![]).with(unknowns.collect()));
    }
    let parts = Parts {
        fmi_version: "2.0",
        id: ("guid", md.guid.clone()),
        interfaces,
        log_categories: md.log_categories.clone(),
        always_log_categories: false,
        variables,
        structure,
    };
    write_document(md, parts)
}

/// What one FMI version's `modelDescription.xml` has in the places where the versions
/// differ; everything else ([`write_document`]) is written the same way for both.
pub(crate) struct Parts {
    /// `fmiVersion`.
    pub fmi_version: &'static str,
    /// The identity attribute of the root: `guid` (FMI 2.0) or `instantiationToken`.
    pub id: (&'static str, String),
    /// The interface elements (`<CoSimulation>`, `<ScheduledExecution>`).
    pub interfaces: Vec<Node>,
    /// `<LogCategories>`, as (name, description).
    pub log_categories: Vec<(String, String)>,
    /// Whether `<LogCategories>` is written when empty (FMI 3.0 always has the standard ones).
    pub always_log_categories: bool,
    /// The children of `<ModelVariables>`.
    pub variables: Vec<Node>,
    /// The children of `<ModelStructure>`.
    pub structure: Vec<Node>,
}

/// One element: written empty without children, else as start, children, end; an XML
/// comment before it when `comment` is set.
pub(crate) struct Node {
    /// A comment written before the element.
    pub comment: Option<String>,
    /// The element name.
    pub tag: &'static str,
    /// Its attributes, in writing order.
    pub attrs: Vec<(&'static str, String)>,
    /// Its child elements.
    pub children: Vec<Node>,
}

impl Node {
    /// An element without comment or children.
    pub(crate) fn new(tag: &'static str, attrs: Vec<(&'static str, String)>) -> Node {
        Node {
            comment: None,
            tag,
            attrs,
            children: Vec::new(),
        }
    }

    /// The element with these children.
    pub(crate) fn with(mut self, children: Vec<Node>) -> Node {
        self.children = children;
        self
    }

    fn write(&self, w: &mut XmlOut) -> Result<(), String> {
        if let Some(c) = &self.comment {
            w.event(Event::Comment(BytesText::new(c)))?;
        }
        if self.children.is_empty() {
            return w.empty(self.tag, &self.attrs);
        }
        w.start(self.tag, &self.attrs)?;
        for c in &self.children {
            c.write(w)?;
        }
        w.end(self.tag)
    }
}

/// The one writer of both versions' `modelDescription.xml`, in the order both schemas
/// prescribe: the root with its attributes, the interfaces, `<UnitDefinitions>`,
/// `<LogCategories>`, `<DefaultExperiment>`, `<ModelVariables>`, `<ModelStructure>`.
pub(crate) fn write_document(md: &ModelDescription, parts: Parts) -> Result<String, String> {
    let mut w = XmlOut::new();
    w.event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    let mut root = vec![
        ("fmiVersion", parts.fmi_version.to_string()),
        ("modelName", md.model_name.clone()),
        parts.id,
    ];
    if !md.description.is_empty() {
        root.push(("description", md.description.clone()));
    }
    if !md.version.is_empty() {
        root.push(("version", md.version.clone()));
    }
    if !md.generation_tool.is_empty() {
        root.push(("generationTool", md.generation_tool.clone()));
    }
    root.push(("variableNamingConvention", "structured".to_string()));
    w.start("fmiModelDescription", &root)?;
    for i in &parts.interfaces {
        i.write(&mut w)?;
    }
    write_unit_definitions(&mut w, md)?;
    if parts.always_log_categories || !parts.log_categories.is_empty() {
        let categories = parts.log_categories.into_iter().map(|(name, description)| {
            let mut a = vec![("name", name)];
            if !description.is_empty() {
                a.push(("description", description));
            }
            Node::new("Category", a)
        });
        Node::new("LogCategories", vec![])
            .with(categories.collect())
            .write(&mut w)?;
    }
    if let Some(de) = md.default_experiment {
        w.empty(
            "DefaultExperiment",
            &[
                ("startTime", format_real(de.start_time)?),
                ("stopTime", format_real(de.stop_time)?),
                ("stepSize", format_real(de.step_size)?),
            ],
        )?;
    }
    w.start("ModelVariables", &[])?;
    for v in &parts.variables {
        v.write(&mut w)?;
    }
    w.end("ModelVariables")?;
    w.start("ModelStructure", &[])?;
    for s in &parts.structure {
        s.write(&mut w)?;
    }
    w.end("ModelStructure")?;
    w.end("fmiModelDescription")?;
    w.finish()
}

/// The checks both versions make of the default experiment: finite times.
pub(crate) fn validate_default_experiment(md: &ModelDescription) -> Result<(), String> {
    if let Some(de) = md.default_experiment {
        for (what, x) in [
            ("startTime", de.start_time),
            ("stopTime", de.stop_time),
            ("stepSize", de.step_size),
        ] {
            format_real(x).map_err(|e| format!("DefaultExperiment {what}: {e}"))?;
        }
    }
    Ok(())
}

/// A variable's unit must be declared in `<UnitDefinitions>` (both versions).
pub(crate) fn validate_unit(
    name: &str,
    unit: Option<&String>,
    units: &HashSet<&str>,
) -> Result<(), String> {
    match unit {
        Some(u) if !units.contains(u.as_str()) => Err(format!(
            "variable {name:?}: unit {u:?} is not declared in UnitDefinitions"
        )),
        _ => Ok(()),
    }
}

/// An element name with its attributes, in writing order.
type Element = (&'static str, Vec<(&'static str, String)>);

/// `<UnitDefinitions>` (the same element in FMI 2.0 and 3.0), none when the model
/// declares no unit.
pub(crate) fn write_unit_definitions(w: &mut XmlOut, md: &ModelDescription) -> Result<(), String> {
    if !md.units.is_empty() {
        w.start("UnitDefinitions", &[])?;
        for u in &md.units {
            // a unit whose meaning is not known gets no <BaseUnit> (not a wrong one)
            let Some(b) = &u.base_unit else {
                w.empty("Unit", &[("name", u.name.clone())])?;
                continue;
            };
            w.start("Unit", &[("name", u.name.clone())])?;
            let mut base: Vec<(&str, String)> = BASE_UNIT_EXPONENTS
                .iter()
                .zip(b.exponents)
                .filter(|(_, e)| *e != 0)
                .map(|(k, e)| (*k, e.to_string()))
                .collect();
            if b.factor != 1.0 {
                base.push(("factor", format_real(b.factor)?));
            }
            w.empty("BaseUnit", &base)?;
            w.end("Unit")?;
        }
        w.end("UnitDefinitions")?;
    }
    Ok(())
}

/// The `<Real>`/`<Integer>`/`<Boolean>`/`<String>` child of a `<ScalarVariable>`.
fn typed_element(kind: &VarKind) -> Result<Element, String> {
    let mut a = Vec::new();
    let tag = match kind {
        VarKind::Real {
            start,
            unit,
            min,
            max,
        } => {
            if let Some(x) = start {
                a.push(("start", format_real(*x)?));
            }
            if let Some(u) = unit {
                a.push(("unit", u.clone()));
            }
            if let Some(x) = min {
                a.push(("min", format_real(*x)?));
            }
            if let Some(x) = max {
                a.push(("max", format_real(*x)?));
            }
            "Real"
        }
        VarKind::Integer { start, min, max } => {
            if let Some(x) = start {
                a.push(("start", x.to_string()));
            }
            if let Some(x) = min {
                a.push(("min", x.to_string()));
            }
            if let Some(x) = max {
                a.push(("max", x.to_string()));
            }
            "Integer"
        }
        VarKind::Boolean { start } => {
            if let Some(x) = start {
                a.push(("start", x.to_string()));
            }
            "Boolean"
        }
        VarKind::String { start } => {
            if let Some(x) = start {
                a.push(("start", x.clone()));
            }
            "String"
        }
    };
    Ok((tag, a))
}

/// Base type name as used for the typed element.
pub fn base_type_name(b: BaseType) -> &'static str {
    match b {
        BaseType::Real => "Real",
        BaseType::Integer => "Integer",
        BaseType::Boolean => "Boolean",
        BaseType::String => "String",
    }
}

/// A thin wrapper over the quick-xml writer that escapes attributes with [`escape_attribute`]
/// (shared by the FMI 2, FMI 3 and fmi-ls-ref writers).
pub(crate) struct XmlOut {
    pub(crate) w: Writer<Vec<u8>>,
}

impl XmlOut {
    /// A writer with two-space indentation.
    pub(crate) fn new() -> Self {
        XmlOut {
            w: Writer::new_with_indent(Vec::new(), b' ', 2),
        }
    }

    /// The text written so far, with a final newline.
    pub(crate) fn finish(self) -> Result<String, String> {
        let mut text = String::from_utf8(self.w.into_inner()).map_err(|e| e.to_string())?;
        text.push('\n');
        Ok(text)
    }

    pub(crate) fn event(&mut self, e: Event<'_>) -> Result<(), String> {
        self.w.write_event(e).map_err(|e| e.to_string())
    }

    fn element<'a>(name: &'a str, attrs: &[(&str, String)]) -> BytesStart<'a> {
        let mut s = BytesStart::new(name);
        for (k, v) in attrs {
            let escaped = escape_attribute(v);
            s.push_attribute(Attribute {
                key: quick_xml::name::QName(k.as_bytes()),
                value: escaped.into_bytes().into(),
            });
        }
        s
    }

    pub(crate) fn start(&mut self, name: &str, attrs: &[(&str, String)]) -> Result<(), String> {
        self.event(Event::Start(Self::element(name, attrs)))
    }

    pub(crate) fn empty(&mut self, name: &str, attrs: &[(&str, String)]) -> Result<(), String> {
        self.event(Event::Empty(Self::element(name, attrs)))
    }

    pub(crate) fn end(&mut self, name: &str) -> Result<(), String> {
        self.event(Event::End(BytesEnd::new(name)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_layer::{
        BaseUnit, Capabilities, DefaultExperiment, Initial, ScalarVariable, UnitDefinition,
        Variability,
    };
    use quick_xml::Reader;
    use std::collections::BTreeMap;

    /// One parsed element: its name and attributes (unescaped).
    #[derive(Debug, Clone)]
    struct El {
        name: String,
        attrs: BTreeMap<String, String>,
        /// Path of ancestor names, e.g. `fmiModelDescription/ModelVariables/ScalarVariable`.
        path: String,
    }

    /// Parses `xml` and returns every start or empty element in document order.
    fn parse(xml: &str) -> Vec<El> {
        let mut r = Reader::from_str(xml);
        let mut stack: Vec<String> = Vec::new();
        let mut out = Vec::new();
        loop {
            let ev = r.read_event().expect("well-formed XML");
            match &ev {
                Event::Start(s) | Event::Empty(s) => {
                    let name = String::from_utf8(s.name().as_ref().to_vec()).unwrap();
                    let mut attrs = BTreeMap::new();
                    for a in s.attributes() {
                        let a = a.expect("valid attribute");
                        let k = String::from_utf8(a.key.as_ref().to_vec()).unwrap();
                        let v = a
                            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                            .expect("valid escape")
                            .into_owned();
                        assert!(attrs.insert(k.clone(), v).is_none(), "duplicate {k}");
                    }
                    let mut path = stack.join("/");
                    if !path.is_empty() {
                        path.push('/');
                    }
                    path.push_str(&name);
                    out.push(El {
                        name: name.clone(),
                        attrs,
                        path,
                    });
                    if matches!(ev, Event::Start(_)) {
                        stack.push(name);
                    }
                }
                Event::End(e) => {
                    let name = String::from_utf8(e.name().as_ref().to_vec()).unwrap();
                    assert_eq!(stack.pop().as_deref(), Some(name.as_str()));
                }
                Event::Eof => break,
                _ => {}
            }
        }
        assert!(stack.is_empty(), "unclosed elements {stack:?}");
        out
    }

    fn real(
        name: &str,
        vr: u32,
        causality: Causality,
        variability: Variability,
        initial: Option<Initial>,
        start: Option<f64>,
        unit: Option<&str>,
    ) -> ScalarVariable {
        ScalarVariable {
            name: name.into(),
            value_reference: vr,
            description: format!("the {name}"),
            causality,
            variability,
            initial,
            kind: VarKind::Real {
                start,
                unit: unit.map(str::to_string),
                min: None,
                max: None,
            },
        }
    }

    fn sample() -> ModelDescription {
        let mut vars = vec![
            real(
                "J_l",
                0,
                Causality::Parameter,
                Variability::Fixed,
                Some(Initial::Exact),
                Some(0.119),
                Some("kg.m2"),
            ),
            real(
                "u",
                1,
                Causality::Input,
                Variability::Continuous,
                None,
                Some(0.0),
                Some("A"),
            ),
            real(
                "y[1]",
                2,
                Causality::Output,
                Variability::Continuous,
                Some(Initial::Calculated),
                None,
                Some("rad"),
            ),
            real(
                "x_hat[1,2]",
                3,
                Causality::Local,
                Variability::Continuous,
                Some(Initial::Calculated),
                None,
                None,
            ),
        ];
        vars[0].kind = VarKind::Real {
            start: Some(0.119),
            unit: Some("kg.m2".into()),
            min: Some(1e-9),
            max: Some(1e3),
        };
        vars[0].description = "load inertia <J_l> & \"quoted\"\nsecond line".into();
        vars.push(ScalarVariable {
            name: "n_steps".into(),
            value_reference: 0,
            description: String::new(),
            causality: Causality::Output,
            variability: Variability::Discrete,
            initial: Some(Initial::Calculated),
            kind: VarKind::Integer {
                start: None,
                min: Some(0),
                max: None,
            },
        });
        vars.push(ScalarVariable {
            name: "saturate".into(),
            value_reference: 0,
            description: "clip u".into(),
            causality: Causality::Parameter,
            variability: Variability::Tunable,
            initial: None,
            kind: VarKind::Boolean { start: Some(true) },
        });
        vars.push(ScalarVariable {
            name: "label".into(),
            value_reference: 0,
            description: "a label".into(),
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: None,
            kind: VarKind::String {
                start: Some("a&b".into()),
            },
        });
        let mut md = ModelDescription {
            model_name: "Sample".into(),
            model_identifier: "Sample".into(),
            guid: String::new(),
            description: "A sample model".into(),
            version: "0.1.0".into(),
            generation_tool: "fmu-build".into(),
            log_categories: vec![
                ("logStatusWarning".into(), "warnings".into()),
                ("design".into(), String::new()),
            ],
            units: vec![
                UnitDefinition {
                    name: "rad".into(),
                    base_unit: Some(BaseUnit {
                        exponents: [0, 0, 0, 0, 0, 0, 0, 1],
                        factor: 1.0,
                    }),
                },
                UnitDefinition {
                    name: "A".into(),
                    base_unit: Some(BaseUnit {
                        exponents: [0, 0, 0, 1, 0, 0, 0, 0],
                        factor: 1.0,
                    }),
                },
                UnitDefinition {
                    name: "kg.m2".into(),
                    base_unit: Some(BaseUnit {
                        exponents: [1, 2, 0, 0, 0, 0, 0, 0],
                        factor: 1.0,
                    }),
                },
                UnitDefinition {
                    name: "deg".into(),
                    base_unit: Some(BaseUnit {
                        exponents: [0, 0, 0, 0, 0, 0, 0, 1],
                        factor: 0.017453292519943295,
                    }),
                },
                UnitDefinition::from_name("counts"),
            ],
            default_experiment: Some(DefaultExperiment {
                start_time: 0.0,
                stop_time: 10.0,
                step_size: 1e-3,
            }),
            capabilities: Capabilities {
                can_handle_variable_communication_step_size: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: false,
                can_be_instantiated_only_once_per_process: false,
            },
            variables: vars,
            outputs: vec![
                Dependency {
                    variable: 2,
                    depends_on: Some(vec![]),
                },
                Dependency {
                    variable: 4,
                    depends_on: None,
                },
            ],
            initial_unknowns: vec![Dependency {
                variable: 2,
                depends_on: Some(vec![0, 1]),
            }],
        };
        md.guid = md.compute_guid();
        md
    }

    #[test]
    fn reals_round_trip_exactly_and_are_xs_double() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.5,
            0.119,
            1e-3,
            1e-7,
            0.1 + 0.2,
            1.0 / 3.0,
            6.02214076e23,
            1e20,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            -f64::MAX,
            std::f64::consts::PI,
        ];
        for x in values {
            let s = format_real(x).unwrap();
            let back: f64 = s.parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x} written as {s}");
            // xs:double lexical space: optional sign, digits, optional '.', optional exponent.
            let (mantissa, exp) = match s.split_once('e') {
                Some((m, e)) => (m, Some(e)),
                None => (s.as_str(), None),
            };
            let m = mantissa.strip_prefix('-').unwrap_or(mantissa);
            assert!(
                !m.is_empty() && m.chars().all(|c| c.is_ascii_digit() || c == '.'),
                "{s}"
            );
            assert!(m.matches('.').count() <= 1, "{s}");
            if let Some(e) = exp {
                let e = e.strip_prefix('-').unwrap_or(e);
                assert!(
                    !e.is_empty() && e.chars().all(|c| c.is_ascii_digit()),
                    "{s}"
                );
            }
        }
        assert_eq!(format_real(1e-3).unwrap(), "0.001");
        assert_eq!(format_real(0.119).unwrap(), "0.119");
        assert_eq!(format_real(1e-7).unwrap(), "1e-7");
        assert_eq!(format_real(250.0).unwrap(), "250.0");
        assert!(format_real(f64::INFINITY).is_err());
        assert!(format_real(f64::NAN).is_err());
    }

    #[test]
    fn attribute_escaping_round_trips() {
        let text = "a<b>&\"c\"'d'\te\nf\rg";
        let xml = format!("<x v=\"{}\"/>", escape_attribute(text));
        let els = parse(&xml);
        assert_eq!(els[0].attrs["v"], text);
    }

    #[test]
    fn writes_header_cosimulation_units_and_experiment() {
        let md = sample();
        let xml = model_description_xml(&md).unwrap();
        assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"));
        let els = parse(&xml);
        let root = &els[0];
        assert_eq!(root.name, "fmiModelDescription");
        assert_eq!(root.attrs["fmiVersion"], "2.0");
        assert_eq!(root.attrs["modelName"], "Sample");
        assert_eq!(root.attrs["guid"], md.guid);
        assert_eq!(root.attrs["variableNamingConvention"], "structured");
        assert_eq!(root.attrs["generationTool"], "fmu-build");
        assert!(!root.attrs.contains_key("generationDateAndTime"));

        let cs = els.iter().find(|e| e.name == "CoSimulation").unwrap();
        assert_eq!(cs.path, "fmiModelDescription/CoSimulation");
        assert_eq!(cs.attrs["modelIdentifier"], "Sample");
        assert_eq!(cs.attrs["canHandleVariableCommunicationStepSize"], "true");
        assert_eq!(cs.attrs["canGetAndSetFMUstate"], "true");
        assert_eq!(cs.attrs["canSerializeFMUstate"], "false");
        assert_eq!(cs.attrs["canBeInstantiatedOnlyOncePerProcess"], "false");
        assert_eq!(cs.attrs["canNotUseMemoryManagementFunctions"], "true");

        let units: Vec<&El> = els.iter().filter(|e| e.name == "Unit").collect();
        assert_eq!(units.len(), 5);
        // a unit that is not known: declared, with no BaseUnit at all
        assert_eq!(units[4].attrs["name"], "counts");
        assert_eq!(
            els.iter().filter(|e| e.name == "BaseUnit").count(),
            4,
            "counts got a BaseUnit"
        );
        assert!(xml.contains("<Unit name=\"counts\"/>"), "{xml}");
        let bases: Vec<&El> = els.iter().filter(|e| e.name == "BaseUnit").collect();
        assert_eq!(bases[0].attrs.len(), 1);
        assert_eq!(bases[0].attrs["rad"], "1");
        assert_eq!(units[2].attrs["name"], "kg.m2");
        assert_eq!(bases[2].attrs["kg"], "1");
        assert_eq!(bases[2].attrs["m"], "2");
        assert!(!bases[2].attrs.contains_key("s"));
        let factor: f64 = bases[3].attrs["factor"].parse().unwrap();
        assert_eq!(factor, 0.017453292519943295);

        let cats: Vec<&El> = els.iter().filter(|e| e.name == "Category").collect();
        assert_eq!(cats[0].attrs["name"], "logStatusWarning");
        assert_eq!(cats[0].attrs["description"], "warnings");
        assert!(!cats[1].attrs.contains_key("description"));

        let de = els.iter().find(|e| e.name == "DefaultExperiment").unwrap();
        assert_eq!(de.attrs["startTime"], "0.0");
        assert_eq!(de.attrs["stopTime"], "10.0");
        assert_eq!(de.attrs["stepSize"], "0.001");

        // Element order required by the FMI 2.0 schema.
        let top: Vec<&str> = els
            .iter()
            .filter(|e| e.path.matches('/').count() == 1)
            .map(|e| e.name.as_str())
            .collect();
        assert_eq!(
            top,
            [
                "CoSimulation",
                "UnitDefinitions",
                "LogCategories",
                "DefaultExperiment",
                "ModelVariables",
                "ModelStructure"
            ]
        );
    }

    #[test]
    fn writes_scalar_variables_with_typed_children() {
        let md = sample();
        let xml = model_description_xml(&md).unwrap();
        let els = parse(&xml);
        let svs: Vec<(usize, &El)> = els
            .iter()
            .enumerate()
            .filter(|(_, e)| e.name == "ScalarVariable")
            .collect();
        assert_eq!(svs.len(), md.variables.len());
        for ((pos, sv), v) in svs.iter().zip(&md.variables) {
            assert_eq!(sv.path, "fmiModelDescription/ModelVariables/ScalarVariable");
            assert_eq!(sv.attrs["name"], v.name);
            assert_eq!(sv.attrs["valueReference"], v.value_reference.to_string());
            assert_eq!(sv.attrs["causality"], v.causality.as_str());
            assert_eq!(sv.attrs["variability"], v.variability.as_str());
            assert_eq!(
                sv.attrs.get("initial").map(String::as_str),
                v.initial.map(Initial::as_str)
            );
            if v.description.is_empty() {
                assert!(!sv.attrs.contains_key("description"));
            } else {
                assert_eq!(sv.attrs["description"], v.description);
            }
            let child = &els[pos + 1];
            assert_eq!(child.name, base_type_name(v.kind.base_type()));
            assert_eq!(
                child.path,
                format!(
                    "fmiModelDescription/ModelVariables/ScalarVariable/{}",
                    child.name
                )
            );
            let num = |k: &str| child.attrs.get(k).map(|s| s.parse::<f64>().unwrap());
            match &v.kind {
                VarKind::Real {
                    start,
                    unit,
                    min,
                    max,
                } => {
                    assert_eq!(num("start"), *start);
                    assert_eq!(num("min"), *min);
                    assert_eq!(num("max"), *max);
                    assert_eq!(child.attrs.get("unit"), unit.as_ref());
                }
                VarKind::Integer { start, min, max } => {
                    let int = |k: &str| child.attrs.get(k).map(|s| s.parse::<i32>().unwrap());
                    assert_eq!(int("start"), *start);
                    assert_eq!(int("min"), *min);
                    assert_eq!(int("max"), *max);
                }
                VarKind::Boolean { start } => {
                    assert_eq!(
                        child.attrs.get("start").map(|s| s == "true"),
                        *start,
                        "{child:?}"
                    );
                }
                VarKind::String { start } => assert_eq!(child.attrs.get("start"), start.as_ref()),
            }
        }
        // The special characters of the first description survive the round trip.
        assert!(svs[0].1.attrs["description"].contains("<J_l> & \"quoted\"\nsecond"));
        assert_eq!(els[svs[0].0 + 1].attrs["start"], "0.119");
        assert_eq!(els[svs[0].0 + 1].attrs["min"], "1e-9");
    }

    #[test]
    fn writes_model_structure_one_based() {
        let md = sample();
        let xml = model_description_xml(&md).unwrap();
        let els = parse(&xml);
        let unknowns: Vec<&El> = els.iter().filter(|e| e.name == "Unknown").collect();
        assert_eq!(unknowns.len(), 3);
        assert_eq!(
            unknowns[0].path,
            "fmiModelDescription/ModelStructure/Outputs/Unknown"
        );
        assert_eq!(unknowns[0].attrs["index"], "3");
        assert_eq!(unknowns[0].attrs["dependencies"], "");
        assert_eq!(unknowns[1].attrs["index"], "5");
        assert!(!unknowns[1].attrs.contains_key("dependencies"));
        assert_eq!(
            unknowns[2].path,
            "fmiModelDescription/ModelStructure/InitialUnknowns/Unknown"
        );
        assert_eq!(unknowns[2].attrs["index"], "3");
        assert_eq!(unknowns[2].attrs["dependencies"], "1 2");
        assert!(xml.contains("dependencies=\"\""));
    }

    #[test]
    fn output_is_deterministic() {
        let md = sample();
        assert_eq!(
            model_description_xml(&md).unwrap(),
            model_description_xml(&md).unwrap()
        );
    }

    #[test]
    fn validate_rejects_broken_tables() {
        let mut md = sample();
        md.variables[1].name = "J_l".into();
        assert!(
            model_description_xml(&md)
                .unwrap_err()
                .contains("duplicate")
        );

        let mut md = sample();
        md.variables[1].value_reference = 0;
        assert!(validate(&md).unwrap_err().contains("value reference 0"));
        // The same value reference on another base type is fine.
        let md = sample();
        assert_eq!(md.variables[4].value_reference, 0);
        validate(&md).unwrap();

        let mut md = sample();
        md.variables[1].kind = VarKind::Real {
            start: Some(0.0),
            unit: Some("N.m".into()),
            min: None,
            max: None,
        };
        assert!(validate(&md).unwrap_err().contains("not declared"));

        let mut md = sample();
        md.variables[1].kind = VarKind::Real {
            start: Some(f64::NAN),
            unit: None,
            min: None,
            max: None,
        };
        assert!(validate(&md).unwrap_err().contains("non-finite"));

        let mut md = sample();
        md.outputs.pop();
        assert!(validate(&md).unwrap_err().contains("Outputs"));

        let mut md = sample();
        md.initial_unknowns[0].depends_on = Some(vec![99]);
        assert!(validate(&md).unwrap_err().contains("out of range"));
    }
}
