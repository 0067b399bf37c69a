//! The generated `documentation/index.html` of an FMU.

use fmi_layer::{ModelDescription, VarKind};

use crate::xml::{base_type_name, format_real};

/// Escapes text for HTML element content and double-quoted attributes.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn opt_real(x: Option<f64>) -> String {
    x.and_then(|x| format_real(x).ok()).unwrap_or_default()
}

fn opt<T: ToString>(x: &Option<T>) -> String {
    x.as_ref().map(T::to_string).unwrap_or_default()
}

/// The variable table as an HTML `<table>`.
pub fn variable_table(md: &ModelDescription) -> String {
    let mut t = String::from(
        "<table>\n<thead><tr><th>#</th><th>name</th><th>valueReference</th><th>type</th>\
         <th>causality</th><th>variability</th><th>initial</th><th>start</th><th>unit</th>\
         <th>min</th><th>max</th><th>description</th></tr></thead>\n<tbody>\n",
    );
    for (i, v) in md.variables.iter().enumerate() {
        let (start, unit, min, max) = match &v.kind {
            VarKind::Real {
                start,
                unit,
                min,
                max,
            } => (opt_real(*start), opt(unit), opt_real(*min), opt_real(*max)),
            VarKind::Integer { start, min, max } => (opt(start), String::new(), opt(min), opt(max)),
            VarKind::Boolean { start } => (opt(start), String::new(), String::new(), String::new()),
            VarKind::String { start } => (opt(start), String::new(), String::new(), String::new()),
        };
        let cells = [
            (i + 1).to_string(),
            v.name.clone(),
            v.value_reference.to_string(),
            base_type_name(v.kind.base_type()).to_string(),
            v.causality.as_str().to_string(),
            v.variability.as_str().to_string(),
            v.initial
                .map(|x| x.as_str().to_string())
                .unwrap_or_default(),
            start,
            unit,
            min,
            max,
            v.description.clone(),
        ];
        t.push_str("<tr>");
        for (k, c) in cells.iter().enumerate() {
            if k == 1 {
                t.push_str(&format!("<td><code>{}</code></td>", escape_html(c)));
            } else {
                t.push_str(&format!("<td>{}</td>", escape_html(c)));
            }
        }
        t.push_str("</tr>\n");
    }
    t.push_str("</tbody>\n</table>\n");
    t
}

/// The whole documentation page: what the FMU is, its variables, and (for the
/// controller) the design report and the configuration it was built with.
pub fn index_html(
    md: &ModelDescription,
    summary: &str,
    design_report: Option<&str>,
    config: Option<(&str, &str)>,
) -> String {
    let title = escape_html(&md.model_name);
    let mut h = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{title}</title>\n<style>\n\
         body {{ font-family: sans-serif; max-width: 75em; margin: 1em auto; }}\n\
         table {{ border-collapse: collapse; }}\n\
         th, td {{ border: 1px solid #999; padding: 0.2em 0.5em; text-align: left; }}\n\
         pre {{ background: #f4f4f4; padding: 0.5em; overflow-x: auto; }}\n\
         </style>\n</head>\n<body>\n<h1>{title}</h1>\n"
    );
    h.push_str(&format!("<p>{}</p>\n", escape_html(summary)));
    if !md.description.is_empty() {
        h.push_str(&format!("<p>{}</p>\n", escape_html(&md.description)));
    }
    h.push_str(&format!(
        "<ul>\n<li>FMI 2.0 Co-Simulation, modelIdentifier <code>{}</code></li>\n\
         <li>version {}, GUID <code>{}</code></li>\n\
         <li>binaries: <code>binaries/&lt;platform&gt;/{}.&lt;so|dll|dylib&gt;</code>, one for each platform folder of the archive</li>\n",
        escape_html(&md.model_identifier),
        escape_html(&md.version),
        escape_html(&md.guid),
        escape_html(&md.model_identifier),
    ));
    if let Some(de) = md.default_experiment {
        h.push_str(&format!(
            "<li>default experiment: {} s to {} s, communication step {} s</li>\n",
            opt_real(Some(de.start_time)),
            opt_real(Some(de.stop_time)),
            opt_real(Some(de.step_size)),
        ));
    }
    h.push_str("</ul>\n<h2>Variables</h2>\n");
    h.push_str(&variable_table(md));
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
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use fmi_layer::{Capabilities, Causality, Dependency, Initial, ScalarVariable, Variability};

    fn md() -> ModelDescription {
        ModelDescription {
            model_name: "M<1>".into(),
            model_identifier: "M".into(),
            guid: "{g}".into(),
            description: "d & d".into(),
            version: "1".into(),
            generation_tool: "t".into(),
            log_categories: vec![],
            units: vec![],
            default_experiment: None,
            capabilities: Capabilities {
                can_handle_variable_communication_step_size: true,
                can_get_and_set_fmu_state: false,
                can_serialize_fmu_state: false,
                can_be_instantiated_only_once_per_process: false,
            },
            variables: vec![ScalarVariable {
                name: "x[1]".into(),
                value_reference: 7,
                description: "a <b>".into(),
                causality: Causality::Output,
                variability: Variability::Continuous,
                initial: Some(Initial::Calculated),
                kind: VarKind::Real {
                    start: None,
                    unit: None,
                    min: Some(-1e-7),
                    max: None,
                },
            }],
            outputs: vec![Dependency {
                variable: 0,
                depends_on: None,
            }],
            initial_unknowns: vec![],
        }
    }

    #[test]
    fn page_escapes_and_lists_variables() {
        let h = index_html(&md(), "s", Some("gain < 1"), Some(("c.toml", "a = \"<\"")));
        assert!(h.contains("<title>M&lt;1&gt;</title>"));
        assert!(h.contains("<td><code>x[1]</code></td><td>7</td><td>Real</td><td>output</td>"));
        assert!(h.contains("<td>-1e-7</td>"));
        assert!(h.contains("<td>a &lt;b&gt;</td>"));
        assert!(h.contains("<pre>gain &lt; 1</pre>"));
        assert!(h.contains("a = &quot;&lt;&quot;"));
        assert_eq!(h.matches("<tr>").count(), 2);
        let plain = index_html(&md(), "s", None, None);
        assert!(!plain.contains("Design report"));
        assert!(!plain.contains("Configuration"));
    }
}
