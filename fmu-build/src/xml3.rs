//! `modelDescription.xml` for FMI 3.0 (3.0.2, the newest 3.0.x of modelica/fmi-standard),
//! written from the FMI 3.0 variable list [`Fmi3Description`] that the FMI 3.0 layer
//! derives from the model's FMI 2.0-style [`ModelDescription`] (one source of truth), plus
//! what the FMI 2.0-style description has and the variable list does not: names, units,
//! log categories, the default experiment.
//!
//! As for FMI 2.0 ([`crate::xml`]) the output is deterministic, so the checked-in copies in
//! `modelDescription/fmi3/` can be compared byte for byte with a fresh build. It follows
//! the schema files of FMI 3.0.2: `fmi3ModelDescription.xsd` (element order: interfaces,
//! `UnitDefinitions`, `LogCategories`, `DefaultExperiment`, `ModelVariables`,
//! `ModelStructure`), `fmi3InterfaceType.xsd` (every capability flag written, none left
//! to its default), `fmi3Variable.xsd` (`<Dimension start="n"/>` children for arrays,
//! start values of an array as one space-separated list, String starts as `<Start
//! value=".."/>` children) and `fmi3Unit.xsd` (the same `<BaseUnit>` as FMI 2.0).
//! tests/python/test_fmi3_files.py validates the result with fmpy's copy of those schemas.

use std::collections::HashSet;

use crate::xml::{
    Node, Parts, format_real, validate_default_experiment, validate_unit, write_document,
};
use fmi_layer::ModelDescription;
use fmi_layer::fmi3::STANDARD_LOG_CATEGORIES_3;
use fmi_layer::fmi3::variables::{Causality3, Fmi3Description, Start, Type3, Variable};

/// The `fmiVersion` of FMI 3.0.x files (FMI 3.0.2, section 2.4.1: "The value for this
/// version is `3.0`").
pub const FMI_VERSION: &str = "3.0";

/// The flags every FMI 3.0 interface element has (`fmi3InterfaceType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommonFlags {
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canGetAndSetFMUState`.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUState`.
    pub can_serialize_fmu_state: bool,
}

/// The `<CoSimulation>` flags beyond [`CommonFlags`] (`fmi3CoSimulation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoSimulationFlags {
    /// `canHandleVariableCommunicationStepSize`.
    pub can_handle_variable_communication_step_size: bool,
    /// `hasEventMode`: whether the FMU may be instantiated with `eventModeUsed = true`.
    pub has_event_mode: bool,
    /// `mightReturnEarlyFromDoStep`.
    pub might_return_early_from_do_step: bool,
}

/// Which interfaces the FMU has, with their flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interfaces {
    /// Flags of every interface.
    pub common: CommonFlags,
    /// `<CoSimulation>`, when the FMU has it.
    pub co_simulation: Option<CoSimulationFlags>,
    /// `<ScheduledExecution>`, when the FMU has it.
    pub scheduled_execution: bool,
}

/// Checks what the writer relies on and FMI 3.0 requires: value references unique across
/// all types, names unique, exactly one independent variable, declared units, finite
/// reals, clocks with their attributes, `<Output>` listing exactly the outputs in order,
/// dependencies naming existing variables, and at least one interface.
pub fn validate(
    md: &ModelDescription,
    d: &Fmi3Description,
    interfaces: &Interfaces,
) -> Result<(), String> {
    if interfaces.co_simulation.is_none() && !interfaces.scheduled_execution {
        return Err("an FMI 3.0 FMU needs at least one interface".into());
    }
    if interfaces.scheduled_execution && d.clocks().next().is_none() {
        return Err("Scheduled Execution needs at least one input clock".into());
    }
    let units: HashSet<&str> = md.units.iter().map(|u| u.name.as_str()).collect();
    let mut names = HashSet::new();
    let mut vrs = HashSet::new();
    for v in &d.variables {
        if !names.insert(v.name.as_str()) {
            return Err(format!("duplicate variable name {:?}", v.name));
        }
        if !vrs.insert(v.value_reference) {
            return Err(format!(
                "variable {:?}: value reference {} is already used (FMI 3.0 value references \
                 are unique across all types)",
                v.name, v.value_reference
            ));
        }
        validate_unit(&v.name, v.unit.as_ref(), &units)?;
        for (what, x) in [("min", v.min), ("max", v.max)] {
            if let Some(x) = x {
                format_real(x).map_err(|e| format!("variable {:?}: {what}: {e}", v.name))?;
            }
        }
        if let Some(Start::Float64(xs)) = &v.start {
            for x in xs {
                format_real(*x).map_err(|e| format!("variable {:?}: start: {e}", v.name))?;
            }
        }
        if let Some(s) = &v.start {
            let n = match s {
                Start::Float64(x) => x.len(),
                Start::Int32(x) => x.len(),
                Start::Boolean(x) => x.len(),
                Start::String(x) => x.len(),
            };
            if n != v.len() {
                return Err(format!(
                    "variable {:?}: {n} start values for {} elements",
                    v.name,
                    v.len()
                ));
            }
        }
        if (v.ty == Type3::Clock) != v.clock.is_some() {
            return Err(format!(
                "variable {:?}: clock attributes on a non-clock or a clock without them",
                v.name
            ));
        }
        if let Some(c) = &v.clock {
            if let Some(x) = c.interval_decimal {
                format_real(x).map_err(|e| format!("clock {:?}: intervalDecimal: {e}", v.name))?;
            }
            format_real(c.shift_decimal)
                .map_err(|e| format!("clock {:?}: shiftDecimal: {e}", v.name))?;
        }
    }
    let independent = d
        .variables
        .iter()
        .filter(|v| v.causality == Causality3::Independent)
        .count();
    if independent != 1 {
        return Err(format!(
            "exactly one independent variable is required, found {independent}"
        ));
    }
    let declared: Vec<u32> = d
        .variables
        .iter()
        .filter(|v| v.causality == Causality3::Output)
        .map(|v| v.value_reference)
        .collect();
    let listed: Vec<u32> = d.outputs.iter().map(|o| o.value_reference).collect();
    if declared != listed {
        return Err(format!(
            "ModelStructure/Output must list every output once, in variable order: outputs \
             {declared:?}, listed {listed:?}"
        ));
    }
    for (list, deps) in [
        ("Output", &d.outputs),
        ("InitialUnknown", &d.initial_unknowns),
    ] {
        for o in deps {
            for vr in std::iter::once(&o.value_reference).chain(o.dependencies.iter().flatten()) {
                if !vrs.contains(vr) {
                    return Err(format!("{list}: value reference {vr} is not a variable"));
                }
            }
        }
    }
    validate_default_experiment(md)
}

/// The log categories the FMI 3.0 layer serves: its standard ones
/// ([`STANDARD_LOG_CATEGORIES_3`]) and the model's own (every category of the FMI 2.0-style
/// table whose name is not a standard one), as (name, description).
pub fn log_categories(md: &ModelDescription) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = STANDARD_LOG_CATEGORIES_3
        .iter()
        .map(|(n, d)| (n.to_string(), d.to_string()))
        .collect();
    for (n, d) in &md.log_categories {
        if !v.iter().any(|(m, _)| m == n) {
            v.push((n.clone(), d.replace("fmi2", "fmi3")));
        }
    }
    v
}

fn flag(b: bool) -> String {
    b.to_string()
}

/// Writes the FMI 3.0 `modelDescription.xml` (after [`validate`]): the one writer
/// (`crate::xml::write_document`) with FMI 3.0's `Parts`.
pub fn model_description_xml(
    md: &ModelDescription,
    d: &Fmi3Description,
    interfaces: &Interfaces,
) -> Result<String, String> {
    // `time` has the unit s: declared even when the model has no other quantity in s
    let md = &fmi_layer::fmi3::variables::with_time_unit(md);
    validate(md, d, interfaces)?;
    let c = interfaces.common;
    let common = |id: &str| -> Vec<(&'static str, String)> {
        vec![
            ("modelIdentifier", id.to_string()),
            ("needsExecutionTool", flag(false)),
            (
                "canBeInstantiatedOnlyOncePerProcess",
                flag(c.can_be_instantiated_only_once_per_process),
            ),
            ("canGetAndSetFMUState", flag(c.can_get_and_set_fmu_state)),
            ("canSerializeFMUState", flag(c.can_serialize_fmu_state)),
            ("providesDirectionalDerivatives", flag(false)),
            ("providesAdjointDerivatives", flag(false)),
            ("providesPerElementDependencies", flag(false)),
        ]
    };
    let mut elements = Vec::new();
    if let Some(cs) = interfaces.co_simulation {
        let mut a = common(&md.model_identifier);
        a.extend([
            (
                "canHandleVariableCommunicationStepSize",
                flag(cs.can_handle_variable_communication_step_size),
            ),
            ("maxOutputDerivativeOrder", "0".to_string()),
            ("providesIntermediateUpdate", flag(false)),
            (
                "mightReturnEarlyFromDoStep",
                flag(cs.might_return_early_from_do_step),
            ),
            ("canReturnEarlyAfterIntermediateUpdate", flag(false)),
            ("hasEventMode", flag(cs.has_event_mode)),
            ("providesEvaluateDiscreteStates", flag(false)),
        ]);
        elements.push(Node::new("CoSimulation", a));
    }
    if interfaces.scheduled_execution {
        elements.push(Node::new(
            "ScheduledExecution",
            common(&md.model_identifier),
        ));
    }
    let mut variables = Vec::with_capacity(d.variables.len());
    for v in &d.variables {
        let mut node = variable(v)?;
        if v.is_array() {
            let dims: Vec<String> = v.dimensions.iter().map(usize::to_string).collect();
            let elems: Vec<String> = v.elements.iter().map(u32::to_string).collect();
            node.comment = Some(format!(
                " {} [{}], FMI 2.0 value references {} ",
                v.name,
                dims.join(", "),
                elems.join(" ")
            ));
        }
        variables.push(node);
    }
    let mut structure = Vec::new();
    for (tag, list) in [
        ("Output", &d.outputs),
        ("InitialUnknown", &d.initial_unknowns),
    ] {
        for o in list {
            let mut a = vec![("valueReference", o.value_reference.to_string())];
            if let Some(deps) = &o.dependencies {
                let joined: Vec<String> = deps.iter().map(u32::to_string).collect();
                a.push(("dependencies", joined.join(" ")));
            }
            structure.push(Node::new(tag, a));
        }
    }
    let parts = Parts {
        fmi_version: FMI_VERSION,
        id: ("instantiationToken", d.instantiation_token.clone()),
        interfaces: elements,
        // the FMI 3.0 layer's standard categories, then the model's own (whose
        // descriptions name the FMI 2.0 functions, `fmi2ExitInitializationMode`: here the
        // FMI 3.0 ones)
        log_categories: log_categories(md),
        always_log_categories: true,
        variables,
        structure,
    };
    write_document(md, parts)
}

/// One `<Float64>`/`<Int32>`/`<Boolean>`/`<String>`/`<Clock>` element.
fn variable(v: &Variable) -> Result<Node, String> {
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
    let int = |x: f64| (x as i32).to_string();
    match v.ty {
        Type3::Float64 => {
            if let Some(u) = &v.unit {
                a.push(("unit", u.clone()));
            }
            if let Some(x) = v.min {
                a.push(("min", format_real(x)?));
            }
            if let Some(x) = v.max {
                a.push(("max", format_real(x)?));
            }
        }
        Type3::Int32 => {
            if let Some(x) = v.min {
                a.push(("min", int(x)));
            }
            if let Some(x) = v.max {
                a.push(("max", int(x)));
            }
        }
        Type3::Clock => {
            let c = v
                .clock
                .as_ref()
                .expect("validated: a clock has its attributes");
            a.push(("canBeDeactivated", flag(c.can_be_deactivated)));
            a.push(("priority", c.priority.to_string()));
            a.push((
                "intervalVariability",
                c.interval_variability.as_str().to_string(),
            ));
            if let Some(x) = c.interval_decimal {
                a.push(("intervalDecimal", format_real(x)?));
                a.push(("shiftDecimal", format_real(c.shift_decimal)?));
            }
            a.push(("supportsFraction", flag(c.supports_fraction)));
        }
        Type3::Boolean | Type3::String => {}
    }
    let mut string_starts: &[String] = &[];
    match &v.start {
        Some(Start::Float64(xs)) => a.push((
            "start",
            xs.iter()
                .map(|x| format_real(*x))
                .collect::<Result<Vec<_>, _>>()?
                .join(" "),
        )),
        Some(Start::Int32(xs)) => a.push((
            "start",
            xs.iter().map(i32::to_string).collect::<Vec<_>>().join(" "),
        )),
        Some(Start::Boolean(xs)) => a.push((
            "start",
            xs.iter().map(bool::to_string).collect::<Vec<_>>().join(" "),
        )),
        Some(Start::String(xs)) => string_starts = xs,
        None => {}
    }
    // fmi3ArrayableVariable's <Dimension> comes before fmi3String's <Start>
    let dims = v
        .dimensions
        .iter()
        .map(|n| Node::new("Dimension", vec![("start", n.to_string())]));
    let starts = string_starts
        .iter()
        .map(|s| Node::new("Start", vec![("value", s.clone())]));
    Ok(Node::new(v.ty.as_str(), a).with(dims.chain(starts).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_layer::{
        BaseUnit, Capabilities, Causality, ClockSpec, DefaultExperiment, Dependency, Initial,
        ScalarVariable, UnitDefinition, VarKind, Variability,
    };
    use quick_xml::Reader;
    use quick_xml::events::Event;
    use std::collections::BTreeMap;

    /// (element name, attributes, ancestor path) of every start/empty element.
    fn parse(xml: &str) -> Vec<(String, BTreeMap<String, String>, String)> {
        let mut r = Reader::from_str(xml);
        let mut stack: Vec<String> = Vec::new();
        let mut out = Vec::new();
        loop {
            let ev = r.read_event().expect("well-formed XML");
            match &ev {
                Event::Start(s) | Event::Empty(s) => {
                    let name = String::from_utf8(s.name().as_ref().to_vec()).unwrap();
                    let attrs = s
                        .attributes()
                        .map(|a| {
                            let a = a.unwrap();
                            (
                                String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                                a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                                    .unwrap()
                                    .into_owned(),
                            )
                        })
                        .collect();
                    out.push((name.clone(), attrs, stack.join("/")));
                    if matches!(ev, Event::Start(_)) {
                        stack.push(name);
                    }
                }
                Event::End(_) => {
                    stack.pop();
                }
                Event::Eof => break,
                _ => {}
            }
        }
        out
    }

    fn sv(
        name: &str,
        vr: u32,
        causality: Causality,
        variability: Variability,
        kind: VarKind,
    ) -> ScalarVariable {
        let initial = match causality {
            Causality::Output => Some(Initial::Calculated),
            Causality::Parameter => Some(Initial::Exact),
            _ => None,
        };
        ScalarVariable {
            name: name.into(),
            value_reference: vr,
            description: format!("the <{name}>"),
            causality,
            variability,
            initial,
            kind,
        }
    }

    fn real(start: Option<f64>, unit: &str) -> VarKind {
        VarKind::Real {
            start,
            unit: (!unit.is_empty()).then(|| unit.to_string()),
            min: None,
            max: None,
        }
    }

    const CLOCKS: &[ClockSpec] = &[ClockSpec {
        name: "tick",
        description: "one sample",
        interval_parameter: "T",
    }];

    fn sample() -> ModelDescription {
        use Causality::*;
        use Variability::*;
        let variables = vec![
            sv("u", 0, Input, Continuous, real(Some(0.0), "A")),
            sv("x[1]", 1, Output, Discrete, real(None, "rad")),
            sv("x[2]", 2, Output, Discrete, real(None, "rad/s")),
            sv("A[1,1]", 3, Parameter, Fixed, real(Some(1.0), "")),
            sv("A[1,2]", 4, Parameter, Fixed, real(Some(0.5), "")),
            sv("A[2,1]", 5, Parameter, Fixed, real(Some(-1e-7), "")),
            sv("A[2,2]", 6, Parameter, Fixed, real(Some(2.0), "")),
            sv("T", 7, Parameter, Fixed, real(Some(1e-3), "s")),
            sv(
                "order",
                0,
                Parameter,
                Fixed,
                VarKind::Integer {
                    start: Some(3),
                    min: Some(1),
                    max: Some(4),
                },
            ),
            sv(
                "on",
                0,
                Parameter,
                Fixed,
                VarKind::Boolean { start: Some(true) },
            ),
            sv(
                "label",
                0,
                Parameter,
                Fixed,
                VarKind::String {
                    start: Some("a&b".into()),
                },
            ),
        ];
        let unit = |name: &str, exponents| UnitDefinition {
            name: name.into(),
            base_unit: Some(BaseUnit {
                exponents,
                factor: 1.0,
            }),
        };
        let mut md = ModelDescription {
            model_name: "Sample".into(),
            model_identifier: "Sample".into(),
            guid: String::new(),
            description: "a sample".into(),
            version: "0.1.0".into(),
            generation_tool: "fmu-build".into(),
            log_categories: vec![
                ("logStatusWarning".into(), "Warnings (fmi2Warning)".into()),
                ("logOwn".into(), "at fmi2ExitInitializationMode".into()),
            ],
            units: vec![
                unit("s", [0, 0, 1, 0, 0, 0, 0, 0]),
                unit("A", [0, 0, 0, 1, 0, 0, 0, 0]),
                unit("rad", [0, 0, 0, 0, 0, 0, 0, 1]),
                unit("rad/s", [0, 0, -1, 0, 0, 0, 0, 1]),
            ],
            default_experiment: Some(DefaultExperiment {
                start_time: 0.0,
                stop_time: 1.0,
                step_size: 1e-3,
            }),
            capabilities: Capabilities {
                can_handle_variable_communication_step_size: true,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
                can_be_instantiated_only_once_per_process: false,
            },
            variables,
            outputs: vec![
                Dependency {
                    variable: 1,
                    depends_on: Some(vec![0]),
                },
                Dependency {
                    variable: 2,
                    depends_on: Some(vec![]),
                },
            ],
            initial_unknowns: vec![
                Dependency {
                    variable: 1,
                    depends_on: None,
                },
                Dependency {
                    variable: 2,
                    depends_on: None,
                },
            ],
        };
        md.guid = md.compute_guid();
        md
    }

    fn interfaces(se: bool) -> Interfaces {
        Interfaces {
            common: CommonFlags {
                can_be_instantiated_only_once_per_process: false,
                can_get_and_set_fmu_state: true,
                can_serialize_fmu_state: true,
            },
            co_simulation: Some(CoSimulationFlags {
                can_handle_variable_communication_step_size: true,
                has_event_mode: false,
                might_return_early_from_do_step: false,
            }),
            scheduled_execution: se,
        }
    }

    #[test]
    fn writes_arrays_types_clock_interfaces_and_structure() {
        let md = sample();
        let d = Fmi3Description::derive(&md, CLOCKS).unwrap();
        let xml = model_description_xml(&md, &d, &interfaces(true)).unwrap();
        let els = parse(&xml);
        let root = &els[0];
        assert_eq!(root.0, "fmiModelDescription");
        assert_eq!(root.1["fmiVersion"], "3.0");
        assert_eq!(root.1["instantiationToken"], d.instantiation_token);
        assert!(!root.1.contains_key("guid"));
        // element order of fmi3ModelDescription.xsd
        let top: Vec<&str> = els
            .iter()
            .filter(|e| e.2 == "fmiModelDescription")
            .map(|e| e.0.as_str())
            .collect();
        assert_eq!(
            top,
            [
                "CoSimulation",
                "ScheduledExecution",
                "UnitDefinitions",
                "LogCategories",
                "DefaultExperiment",
                "ModelVariables",
                "ModelStructure"
            ]
        );
        let get = |name: &str| {
            els.iter()
                .find(|e| {
                    e.2 == "fmiModelDescription/ModelVariables"
                        && e.1.get("name").map(String::as_str) == Some(name)
                })
                .unwrap_or_else(|| panic!("{name}"))
        };
        let cs = els.iter().find(|e| e.0 == "CoSimulation").unwrap();
        for (k, v) in [
            ("hasEventMode", "false"),
            ("mightReturnEarlyFromDoStep", "false"),
            ("canReturnEarlyAfterIntermediateUpdate", "false"),
            ("providesIntermediateUpdate", "false"),
            ("canHandleVariableCommunicationStepSize", "true"),
            ("canGetAndSetFMUState", "true"),
            ("canSerializeFMUState", "true"),
            ("maxOutputDerivativeOrder", "0"),
        ] {
            assert_eq!(cs.1[k], v, "{k}");
        }
        let se = els.iter().find(|e| e.0 == "ScheduledExecution").unwrap();
        assert_eq!(se.1["canGetAndSetFMUState"], "true");
        assert!(!se.1.contains_key("hasEventMode"));
        // time first, independent, no initial, no start
        let time = get("time");
        assert_eq!(
            (time.0.as_str(), time.1["valueReference"].as_str()),
            ("Float64", "0")
        );
        assert_eq!(time.1["causality"], "independent");
        assert!(!time.1.contains_key("initial") && !time.1.contains_key("start"));
        // a vector whose elements differ in unit: no unit, one Dimension
        let x = get("x");
        assert!(!x.1.contains_key("unit"));
        let x_pos = els
            .iter()
            .position(|e| e.1.get("name") == Some(&"x".to_string()))
            .unwrap();
        assert_eq!(els[x_pos + 1].0, "Dimension");
        assert_eq!(els[x_pos + 1].1["start"], "2");
        assert_eq!(
            els[x_pos + 1].2,
            "fmiModelDescription/ModelVariables/Float64"
        );
        // a matrix: two Dimensions, row-major start values
        let a = get("A");
        assert_eq!(a.1["start"], "1.0 0.5 -1e-7 2.0");
        let a_pos = els
            .iter()
            .position(|e| e.0 == "Float64" && e.1.get("name") == Some(&"A".to_string()))
            .unwrap();
        assert_eq!(
            (
                els[a_pos + 1].1["start"].as_str(),
                els[a_pos + 2].1["start"].as_str()
            ),
            ("2", "2")
        );
        assert_eq!(get("u").1["unit"], "A");
        let order = get("order");
        assert_eq!(order.0, "Int32");
        assert_eq!(
            (
                order.1["start"].as_str(),
                order.1["min"].as_str(),
                order.1["max"].as_str()
            ),
            ("3", "1", "4")
        );
        assert_eq!(get("on").0, "Boolean");
        assert_eq!(get("on").1["start"], "true");
        // a String's start is a <Start value=".."/> child
        let label = get("label");
        assert!(!label.1.contains_key("start"));
        let l_pos = els
            .iter()
            .position(|e| e.1.get("name") == Some(&"label".to_string()))
            .unwrap();
        assert_eq!(els[l_pos + 1].0, "Start");
        assert_eq!(els[l_pos + 1].1["value"], "a&b");
        // the clock
        let tick = get("tick");
        assert_eq!(tick.0, "Clock");
        assert_eq!(tick.1["causality"], "input");
        assert_eq!(tick.1["intervalVariability"], "fixed");
        assert_eq!(tick.1["priority"], "0");
        assert!(!tick.1.contains_key("intervalDecimal"));
        // value references unique across types
        let vrs: Vec<&str> = els
            .iter()
            .filter(|e| e.2 == "fmiModelDescription/ModelVariables")
            .map(|e| e.1["valueReference"].as_str())
            .collect();
        let unique: HashSet<&&str> = vrs.iter().collect();
        assert_eq!(unique.len(), vrs.len());
        // FMI 3.0 model structure in value references
        let outs: Vec<(&str, &str)> = els
            .iter()
            .filter(|e| e.0 == "Output")
            .map(|e| (e.1["valueReference"].as_str(), e.1["dependencies"].as_str()))
            .collect();
        let (xv, uv) = (
            x.1["valueReference"].as_str(),
            get("u").1["valueReference"].as_str(),
        );
        assert_eq!(outs, [(xv, uv)]);
        let iu: Vec<&str> = els
            .iter()
            .filter(|e| e.0 == "InitialUnknown")
            .map(|e| e.1["valueReference"].as_str())
            .collect();
        assert_eq!(iu, [xv]);
        // category descriptions name the FMI 3.0 statuses
        assert!(xml.contains("Warnings (fmi3Warning)"), "{xml}");
        assert!(!xml.contains("fmi2"), "{xml}");
        assert!(
            xml.contains(
                "<Category name=\"logOwn\" description=\"at fmi3ExitInitializationMode\"/>"
            )
        );
        assert_eq!(
            xml,
            model_description_xml(&md, &d, &interfaces(true)).unwrap()
        );
    }

    #[test]
    fn refuses_what_fmi3_does_not_allow() {
        let md = sample();
        let d = Fmi3Description::derive(&md, CLOCKS).unwrap();
        let none = Interfaces {
            co_simulation: None,
            scheduled_execution: false,
            ..interfaces(false)
        };
        assert!(validate(&md, &d, &none).unwrap_err().contains("interface"));
        let no_clock = Fmi3Description::derive(&md, &[]).unwrap();
        assert!(
            validate(&md, &no_clock, &interfaces(true))
                .unwrap_err()
                .contains("clock")
        );
        let mut dup = d.clone();
        dup.variables[2].value_reference = dup.variables[1].value_reference;
        assert!(
            validate(&md, &dup, &interfaces(true))
                .unwrap_err()
                .contains("unique across all types")
        );
        let mut bad = d.clone();
        bad.variables[1].unit = Some("N".into());
        assert!(
            validate(&md, &bad, &interfaces(true))
                .unwrap_err()
                .contains("not declared")
        );
        let mut bad = d.clone();
        bad.outputs.clear();
        assert!(
            validate(&md, &bad, &interfaces(true))
                .unwrap_err()
                .contains("Output")
        );
        let mut bad = d.clone();
        bad.initial_unknowns[0].dependencies = Some(vec![999]);
        assert!(
            validate(&md, &bad, &interfaces(true))
                .unwrap_err()
                .contains("999")
        );
        let mut bad = d.clone();
        bad.variables[1].start = Some(Start::Float64(vec![f64::NAN]));
        assert!(
            validate(&md, &bad, &interfaces(true))
                .unwrap_err()
                .contains("non-finite")
        );
        let mut bad = d;
        bad.variables[0].causality = fmi_layer::fmi3::variables::Causality3::Local;
        assert!(
            validate(&md, &bad, &interfaces(true))
                .unwrap_err()
                .contains("independent")
        );
    }
}
