//! The FMI 3.0 FMUs: `target/fmu/fmi3/UdeSmcController.fmu` (Co-Simulation and Scheduled
//! Execution) and `target/fmu/fmi3/FlexibleJoint.fmu` (Co-Simulation), from the same
//! model cores and configuration as the FMI 2.0 ones.
//!
//! Everything FMI 3.0-specific fmu-build does is here and in [`crate::xml3`]: the FMI 3.0
//! variable list (derived by `fmi_layer::fmi3::variables` from the model's FMI 2.0-style
//! table and its clocks), the interfaces and their flags, the documentation page, and the
//! binaries of the thin cdylib crates `fmus/controller-fmi3` and `fmus/plant-fmi3`. The
//! binaries go to `binaries/<platform tuple>/` (section 2.5.1.4; [`crate::platform`])
//! and the FMUs carry the same reference results as the FMI 2.0 FMUs ([`crate::lsref`]).

use std::fs;
use std::path::Path;

use fmi_layer::fmi3::Capabilities3;
use fmi_layer::fmi3::variables::{Fmi3Description, Start, Type3};
use fmi_layer::{Model, ModelDescription};

use crate::doc::escape_html;
use crate::package::Prepared;
use crate::xml::format_real;
use crate::xml3::{self, CoSimulationFlags, CommonFlags, Interfaces};
use crate::{controller, lsref, plant};

/// The output subdirectory of the FMI 3.0 FMUs (`target/fmu/fmi3/`), also of their
/// checked-in XML (`modelDescription/fmi3/`).
pub const SUBDIR: &str = "fmi3";

/// The cargo package of the controller's FMI 3.0 binary.
pub const CONTROLLER_CRATE: &str = "udesmc-controller-fmi3";

/// The cargo package of the plant's FMI 3.0 binary.
pub const PLANT_CRATE: &str = "flexjoint-fmi3";

/// The interfaces and flags of an FMU whose model has this description and these clocks:
/// what the FMI 3.0 layer implements ([`Capabilities3::of`]), nothing more. Co-Simulation
/// for every model (the same timing as FMI 2.0, any step size; `fmi3DoStep` never returns
/// early), event mode and Scheduled Execution for a model with clocks (the controller).
pub fn interfaces(md: &ModelDescription, clocks: &[fmi_layer::ClockSpec]) -> Interfaces {
    let c = Capabilities3::of(md, clocks);
    Interfaces {
        common: CommonFlags {
            can_be_instantiated_only_once_per_process: c.can_be_instantiated_only_once_per_process,
            can_get_and_set_fmu_state: c.can_get_and_set_fmu_state,
            can_serialize_fmu_state: c.can_serialize_fmu_state,
        },
        co_simulation: Some(CoSimulationFlags {
            can_handle_variable_communication_step_size: c
                .can_handle_variable_communication_step_size,
            has_event_mode: c.has_event_mode,
            might_return_early_from_do_step: false,
        }),
        scheduled_execution: c.scheduled_execution,
    }
}

/// The controller's interfaces: Co-Simulation (with event mode) and Scheduled Execution.
pub fn controller_interfaces(md: &ModelDescription) -> Interfaces {
    interfaces(md, udesmc::fmu::ControllerFmu::CLOCKS)
}

/// The plant's interfaces: Co-Simulation only (the README's "Which FMU for which tool"
/// says why no Model Exchange).
pub fn plant_interfaces(md: &ModelDescription) -> Interfaces {
    interfaces(md, flexjoint::fmu::FlexibleJointFmu::CLOCKS)
}

const CONTROLLER_SUMMARY: &str = "The udesmc observer-based sliding-mode controller \
(uncertainty and disturbance estimator, UDE) as an FMI 3.0 FMU with two interfaces: \
Co-Simulation (the same timing as the FMI 2.0 FMU: samples at t_start + k T_s, any \
communication step) and Scheduled Execution (one activation of the input clock `sample` \
runs exactly one sample: latch u_k from u_m, then update the observer with y and u_k). \
It was designed by fmu-build from the configuration shown below, which it also ships as \
resources/config.toml and reads when it is instantiated.";

const PLANT_SUMMARY: &str = "The flexible-joint plant (a motor and a link coupled by a \
torsional spring, two-mass model) as an FMI 3.0 Co-Simulation FMU, to be driven by the \
UdeSmcController FMU or any other master.";

/// The FMI 3.0 variable list of the controller designed from `md`.
pub fn controller_variables(md: &ModelDescription) -> Result<Fmi3Description, String> {
    Fmi3Description::derive(md, udesmc::fmu::ControllerFmu::CLOCKS)
}

/// The FMI 3.0 variable list of the plant.
pub fn plant_variables(md: &ModelDescription) -> Result<Fmi3Description, String> {
    Fmi3Description::derive(md, flexjoint::fmu::FlexibleJointFmu::CLOCKS)
}

fn start_text(s: &Option<Start>) -> Result<String, String> {
    Ok(match s {
        None => String::new(),
        Some(Start::Float64(x)) => x
            .iter()
            .map(|x| format_real(*x))
            .collect::<Result<Vec<_>, _>>()?
            .join(" "),
        Some(Start::Int32(x)) => x.iter().map(i32::to_string).collect::<Vec<_>>().join(" "),
        Some(Start::Boolean(x)) => x.iter().map(bool::to_string).collect::<Vec<_>>().join(" "),
        Some(Start::String(x)) => x.join(" "),
    })
}

/// The FMI 3.0 variable table as an HTML `<table>` (the README's FMI 3.0 table is checked
/// against the same list, see [`markdown_table`]).
pub fn variable_table(d: &Fmi3Description) -> Result<String, String> {
    let mut t = String::from(
        "<table>\n<thead><tr><th>name</th><th>valueReference</th><th>type</th>\
         <th>dimensions</th><th>causality</th><th>variability</th><th>initial</th>\
         <th>start</th><th>unit</th><th>description</th></tr></thead>\n<tbody>\n",
    );
    for v in &d.variables {
        let cells = [
            v.value_reference.to_string(),
            v.ty.as_str().to_string(),
            dims(&v.dimensions),
            v.causality.as_str().to_string(),
            v.variability.as_str().to_string(),
            v.initial
                .map(|i| i.as_str().to_string())
                .unwrap_or_default(),
            start_text(&v.start)?,
            unit_text(v),
            v.description.clone(),
        ];
        t.push_str(&format!(
            "<tr><td><code>{}</code></td>",
            escape_html(&v.name)
        ));
        for c in cells {
            t.push_str(&format!("<td>{}</td>", escape_html(&c)));
        }
        t.push_str("</tr>\n");
    }
    t.push_str("</tbody>\n</table>\n");
    Ok(t)
}

fn dims(d: &[usize]) -> String {
    if d.is_empty() {
        String::new()
    } else {
        format!(
            "[{}]",
            d.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// The unit shown for a variable: its unit, or for an array whose elements differ in unit
/// (FMI 3.0 arrays have one unit, so the XML gives none) the elements' units.
fn unit_text(v: &fmi_layer::fmi3::variables::Variable) -> String {
    if let Some(u) = &v.unit {
        return u.clone();
    }
    if v.ty == Type3::Float64 && v.element_units.iter().any(Option::is_some) {
        let each: Vec<&str> = v
            .element_units
            .iter()
            .map(|u| u.as_deref().unwrap_or("1"))
            .collect();
        return format!("(none; elements: {})", each.join(", "));
    }
    String::new()
}

/// The FMI 3.0 variable table in Markdown, one row per variable (the README's table):
/// name, value reference, type, dimensions, causality, variability, unit.
pub fn markdown_table(d: &Fmi3Description) -> String {
    let mut t = String::from(
        "| name | vr | type | dimensions | causality | variability | unit |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for v in &d.variables {
        let mut unit = unit_text(v);
        if unit.starts_with("(none") {
            unit = unit
                .replace("(none; elements: ", "per element: ")
                .replace(')', "");
        }
        t.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} | {} |\n",
            v.name,
            v.value_reference,
            v.ty.as_str(),
            dims(&v.dimensions),
            v.causality.as_str(),
            v.variability.as_str(),
            unit.replace('|', "\\|"),
        ));
    }
    t
}

/// The FMI 3.0 documentation page.
pub fn index_html(
    md: &ModelDescription,
    d: &Fmi3Description,
    interfaces: &Interfaces,
    summary: &str,
    design_report: Option<&str>,
    config: Option<(&str, &str)>,
) -> Result<String, String> {
    let title = escape_html(&md.model_name);
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title} (FMI 3.0)</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 75em; margin: 1em auto; }}\n\
         table {{ border-collapse: collapse; }}\n\
         th, td {{ border: 1px solid #999; padding: 0.2em 0.5em; text-align: left; }}\n\
         pre {{ background: #f4f4f4; padding: 0.5em; overflow-x: auto; }}\n\
         </style>\n</head>\n<body>\n<h1>{title} (FMI 3.0)</h1>\n"
    );
    h.push_str(&format!("<p>{}</p>\n", escape_html(summary)));
    if !md.description.is_empty() {
        h.push_str(&format!("<p>{}</p>\n", escape_html(&md.description)));
    }
    let mut kinds = Vec::new();
    if interfaces.co_simulation.is_some() {
        kinds.push("Co-Simulation");
    }
    if interfaces.scheduled_execution {
        kinds.push("Scheduled Execution");
    }
    h.push_str(&format!(
        "<ul>\n<li>FMI 3.0 {}, modelIdentifier <code>{}</code></li>\n\
         <li>version {}, instantiationToken <code>{}</code></li>\n\
         <li>binaries: <code>binaries/&lt;platform&gt;/{}.&lt;so|dll|dylib&gt;</code>, one for each platform tuple folder of the archive</li>\n",
        kinds.join(" and "),
        escape_html(&md.model_identifier),
        escape_html(&md.version),
        escape_html(&d.instantiation_token),
        escape_html(&md.model_identifier),
    ));
    if let Some(de) = md.default_experiment {
        h.push_str(&format!(
            "<li>default experiment: {} s to {} s, communication step {} s</li>\n",
            format_real(de.start_time)?,
            format_real(de.stop_time)?,
            format_real(de.step_size)?,
        ));
    }
    h.push_str("</ul>\n<h2>Variables</h2>\n");
    h.push_str(&variable_table(d)?);
    if let Some(report) = design_report {
        h.push_str("<h2>Design report</h2>\n<pre>");
        h.push_str(&escape_html(report));
        h.push_str("</pre>\n");
    }
    if let Some((name, text)) = config {
        h.push_str(&format!(
            "<h2>Configuration</h2>\n<p>Built from <code>{}</code>, shipped as \
             <code>resources/config.toml</code>:</p>\n<pre>",
            escape_html(name)
        ));
        h.push_str(&escape_html(text));
        h.push_str("</pre>\n");
    }
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

fn with_references(
    md: &ModelDescription,
    html: String,
    default_build: bool,
) -> Result<(String, lsref::ArchiveFiles), String> {
    let extra =
        lsref::for_model(&crate::cargo::source_root(), md, default_build)?.unwrap_or_default();
    let html = if extra.is_empty() {
        html
    } else {
        lsref::link_from_index(&html)
    };
    Ok((html, extra))
}

/// Designs the controller from `config_path` and prepares its FMI 3.0 FMU (the design
/// report is printed by the FMI 2.0 preparation, not again here).
pub fn prepare_controller(config_path: &Path, shown_name: &str) -> Result<Prepared, String> {
    // `extends` resolved: the FMU's resources/config.toml needs no other file
    let text = udesmc::config::Config::resolve_file(config_path)
        .map_err(|e| format!("invalid controller configuration: {e}"))?;
    let designed = controller::design(&text).map_err(|e| format!("{shown_name}: {e}"))?;
    let md = designed.description;
    let d = controller_variables(&md)?;
    let interfaces = controller_interfaces(&md);
    let xml = xml3::model_description_xml(&md, &d, &interfaces)?;
    let html = index_html(
        &md,
        &d,
        &interfaces,
        CONTROLLER_SUMMARY,
        Some(&designed.report),
        Some((shown_name, &text)),
    )?;
    let default_text =
        fs::read_to_string(crate::cargo::source_root().join(crate::controller::DEFAULT_CONFIG))
            .ok();
    let (documentation_html, extra_files) =
        with_references(&md, html, default_text.as_deref() == Some(&text))?;
    Ok(Prepared {
        description: md,
        xml,
        crate_name: CONTROLLER_CRATE,
        resources: vec![("config.toml".into(), text.into_bytes())],
        documentation_html,
        extra_files,
        fmi3: true,
    })
}

/// Prepares the plant's FMI 3.0 FMU.
pub fn prepare_plant() -> Result<Prepared, String> {
    let md = plant::description()?;
    let d = plant_variables(&md)?;
    let interfaces = plant_interfaces(&md);
    let xml = xml3::model_description_xml(&md, &d, &interfaces)?;
    let html = index_html(&md, &d, &interfaces, PLANT_SUMMARY, None, None)?;
    let (documentation_html, extra_files) = with_references(&md, html, true)?;
    Ok(Prepared {
        description: md,
        xml,
        crate_name: PLANT_CRATE,
        resources: vec![],
        documentation_html,
        extra_files,
        fmi3: true,
    })
}

/// The first line of the README's generated FMI 3.0 variable tables.
pub const README_BEGIN: &str = "<!-- begin fmi3-variables: generated by `cargo run -p fmu-build -- \
--write-readme-fmi3-tables README.md`, checked by fmu-build/tests/readme_fmi3.rs; do not edit -->";

/// The last line of that block.
pub const README_END: &str = "<!-- end fmi3-variables -->";

/// The README block: the FMI 3.0 variables of the controller (default configuration)
/// and of the plant, from the same derivation the FMUs are built with.
pub fn readme_block() -> Result<String, String> {
    let root = crate::cargo::source_root();
    let text = fs::read_to_string(root.join(crate::controller::DEFAULT_CONFIG))
        .map_err(|e| format!("cannot read {}: {e}", crate::controller::DEFAULT_CONFIG))?;
    let controller = controller::design(&text)
        .map_err(|e| e.to_string())?
        .description;
    let c = controller_variables(&controller)?;
    let plant = plant::description()?;
    let p = plant_variables(&plant)?;
    Ok(format!(
        "{README_BEGIN}\n\n`UdeSmcController` (`{}`, instantiationToken `{}`):\n\n{}\n\
         `FlexibleJoint` (instantiationToken `{}`):\n\n{}\n{README_END}",
        crate::controller::DEFAULT_CONFIG,
        c.instantiation_token,
        markdown_table(&c),
        p.instantiation_token,
        markdown_table(&p),
    ))
}

/// The README block of `text` (from the begin line to the end line), or why there is none.
pub fn block_of(text: &str) -> Result<&str, String> {
    let start = text
        .find(README_BEGIN)
        .ok_or("no line `<!-- begin fmi3-variables: ...` in the README")?;
    let end = text[start..]
        .find(README_END)
        .ok_or("no line `<!-- end fmi3-variables -->` after the begin line")?;
    Ok(&text[start..start + end + README_END.len()])
}

/// `text` with its block replaced by `block`.
pub fn replace_block(text: &str, block: &str) -> Result<String, String> {
    let old = block_of(text)?;
    Ok(text.replacen(old, block, 1))
}
