//! The units an FMU declares for its real variables, read from its
//! `modelDescription.xml`: what the run's summary file records for each log column
//! ([`crate::sidecar`]) and what `flexjoint-run plot` labels its axes with.
//!
//! FMI 2.0: `<ScalarVariable name=..><Real unit=.. declaredType=../>`, the type's unit
//! from `<TypeDefinitions><SimpleType name=..><Real unit=../>` when the variable has
//! none of its own. FMI 3.0: `<Float64 name=.. unit=.. declaredType=..>` (and
//! `<Float32>`), the type's from `<Float64Type name=.. unit=..>`; an array variable's
//! unit is that of each of its elements (`x_hat` for the log's `x_hat[1]`..).
//! (The `fmi` crate's FMI 3 schema cannot read `unit` on `<Float64>`, see
//! [`crate::import::archive::fmi3_schema_workaround`], so the file is read here with quick-xml.)

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use quick_xml::Reader;
use quick_xml::events::{BytesStart, Event};

/// Units by variable name; `None` for a variable that declares no unit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Units {
    by_name: HashMap<String, Option<String>>,
}

/// What is known about a column's unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitOf<'a> {
    /// The variable declares this unit.
    Declared(&'a str),
    /// The variable is there and declares no unit.
    None,
    /// No variable of that name is known.
    Unknown,
}

impl Units {
    /// From `(name, unit)` pairs (e.g. the columns of a run's summary file).
    pub fn from_pairs<I, S>(pairs: I) -> Self
    where
        I: IntoIterator<Item = (S, Option<String>)>,
        S: Into<String>,
    {
        Units {
            by_name: pairs.into_iter().map(|(n, u)| (n.into(), u)).collect(),
        }
    }

    /// The unit of `name`; for an array element `a[i]` that the map does not name
    /// itself, the unit of the array `a` (FMI 3.0).
    pub fn of(&self, name: &str) -> UnitOf<'_> {
        let found = self.by_name.get(name).or_else(|| {
            let base = name.strip_suffix(']')?.rsplit_once('[')?.0;
            self.by_name.get(base)
        });
        match found {
            Some(Some(u)) => UnitOf::Declared(u),
            Some(None) => UnitOf::None,
            None => UnitOf::Unknown,
        }
    }

    /// [`Self::of`] as an owned value: `Some(unit)` if one is declared.
    pub fn declared(&self, name: &str) -> Option<String> {
        match self.of(name) {
            UnitOf::Declared(u) => Some(u.to_string()),
            _ => None,
        }
    }

    /// Read the `modelDescription.xml` inside the FMU archive at `path`.
    pub fn from_fmu(path: &Path) -> Result<Self, String> {
        let file = std::fs::File::open(path)
            .map_err(|e| format!("cannot open the FMU {}: {e}", path.display()))?;
        let mut zip = zip::ZipArchive::new(file)
            .map_err(|e| format!("{} is not a zip archive: {e}", path.display()))?;
        let mut entry = zip.by_name("modelDescription.xml").map_err(|_| {
            format!(
                "{} is not an FMU: no modelDescription.xml at the archive root",
                path.display()
            )
        })?;
        let mut xml = String::new();
        entry
            .read_to_string(&mut xml)
            .map_err(|e| format!("{}: modelDescription.xml: {e}", path.display()))?;
        Self::from_model_description(&xml)
            .map_err(|e| format!("{}: modelDescription.xml: {e}", path.display()))
    }

    /// Read the `modelDescription.xml` file at `path` (e.g. in an unpacked FMU).
    pub fn from_model_description_file(path: &Path) -> Result<Self, String> {
        let xml = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Self::from_model_description(&xml).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parse the text of a `modelDescription.xml` (FMI 2.0 or 3.0).
    pub fn from_model_description(xml: &str) -> Result<Self, String> {
        // variable -> (own unit, declared type); type -> unit
        let mut vars: Vec<(String, Option<String>, Option<String>)> = Vec::new();
        let mut types: HashMap<String, Option<String>> = HashMap::new();
        let mut stack: Vec<Vec<u8>> = Vec::new();
        // the FMI 2.0 <ScalarVariable> or <SimpleType> whose type element comes next
        let mut scalar: Option<String> = None;
        let mut simple_type: Option<String> = None;
        let mut r = Reader::from_str(xml);
        loop {
            let ev = r
                .read_event()
                .map_err(|e| format!("not well-formed XML at byte {}: {e}", r.error_position()))?;
            let (s, empty) = match &ev {
                Event::Start(s) => (s, false),
                Event::Empty(s) => (s, true),
                Event::End(_) => {
                    if let Some(name) = stack.pop() {
                        match name.as_slice() {
                            b"ScalarVariable" => scalar = None,
                            b"SimpleType" => simple_type = None,
                            _ => {}
                        }
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = s.name().as_ref().to_vec();
            let parent = stack.last().map(Vec::as_slice);
            match (parent, name.as_slice()) {
                // FMI 2.0
                (Some(b"ModelVariables"), b"ScalarVariable") => scalar = attr(s, "name")?,
                (Some(b"ScalarVariable"), b"Real") => {
                    if let Some(n) = scalar.clone() {
                        vars.push((n, attr(s, "unit")?, attr(s, "declaredType")?));
                    }
                }
                (Some(b"TypeDefinitions"), b"SimpleType") => simple_type = attr(s, "name")?,
                (Some(b"SimpleType"), b"Real") => {
                    if let Some(n) = simple_type.clone() {
                        types.insert(n, attr(s, "unit")?);
                    }
                }
                // FMI 3.0
                (Some(b"ModelVariables"), b"Float64" | b"Float32") => {
                    if let Some(n) = attr(s, "name")? {
                        vars.push((n, attr(s, "unit")?, attr(s, "declaredType")?));
                    }
                }
                (Some(b"TypeDefinitions"), b"Float64Type" | b"Float32Type") => {
                    if let Some(n) = attr(s, "name")? {
                        types.insert(n, attr(s, "unit")?);
                    }
                }
                _ => {}
            }
            if !empty {
                stack.push(name);
            }
        }
        let by_name = vars
            .into_iter()
            .map(|(n, unit, ty)| {
                let unit = unit.or_else(|| ty.and_then(|t| types.get(&t).cloned().flatten()));
                (n, unit)
            })
            .collect();
        Ok(Units { by_name })
    }
}

/// The value of attribute `key` of `s`, unescaped.
fn attr(s: &BytesStart<'_>, key: &str) -> Result<Option<String>, String> {
    let a = s.try_get_attribute(key).map_err(|e| {
        format!(
            "bad attribute in <{}>: {e}",
            String::from_utf8_lossy(s.name().as_ref())
        )
    })?;
    a.map(|a| {
        a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map(|v| v.into_owned())
            .map_err(|e| format!("bad `{key}` value: {e}"))
    })
    .transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fmi2_units_and_declared_types() {
        let xml = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="2.0">
  <TypeDefinitions>
    <SimpleType name="Current"><Real unit="A"/></SimpleType>
    <SimpleType name="Plain"><Real/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="u" causality="output"><Real unit="mA"/></ScalarVariable>
    <ScalarVariable name="e_hat[1]" causality="output"><Real declaredType="Current"/></ScalarVariable>
    <ScalarVariable name="e_hat[2]" causality="output"><Real declaredType="Current" unit="A/s"/></ScalarVariable>
    <ScalarVariable name="sigma" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="p" causality="parameter"><Real declaredType="Plain"/></ScalarVariable>
    <ScalarVariable name="n" causality="parameter"><Integer/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>"#;
        let u = Units::from_model_description(xml).unwrap();
        assert_eq!(u.of("u"), UnitOf::Declared("mA"));
        assert_eq!(u.of("e_hat[1]"), UnitOf::Declared("A"));
        assert_eq!(u.of("e_hat[2]"), UnitOf::Declared("A/s"));
        assert_eq!(u.of("sigma"), UnitOf::None);
        assert_eq!(u.of("p"), UnitOf::None);
        assert_eq!(u.of("n"), UnitOf::Unknown, "Integer variables are not read");
        assert_eq!(u.of("e_hat[3]"), UnitOf::Unknown);
    }

    #[test]
    fn fmi3_units_arrays_and_declared_types() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0">
  <TypeDefinitions><Float64Type name="Angle" unit="rad"/></TypeDefinitions>
  <ModelVariables>
    <Float64 name="y" causality="input" declaredType="Angle"/>
    <Float64 name="u" causality="output" unit="A"/>
    <Float64 name="x_hat" causality="output" unit="rad"><Dimension start="4"/></Float64>
    <Float64 name="e_hat" causality="output"><Dimension start="4"/></Float64>
  </ModelVariables>
</fmiModelDescription>"#;
        let u = Units::from_model_description(xml).unwrap();
        assert_eq!(u.of("y"), UnitOf::Declared("rad"));
        assert_eq!(u.of("u"), UnitOf::Declared("A"));
        assert_eq!(u.of("x_hat[3]"), UnitOf::Declared("rad"));
        assert_eq!(u.of("e_hat[1]"), UnitOf::None);
        assert_eq!(u.of("z[1]"), UnitOf::Unknown);
        assert!(Units::from_model_description("<a><b></a>").is_err());
    }

    /// The controller's own descriptions (the files fmu-build writes into the FMUs).
    #[test]
    fn the_controller_declares_e_hat_in_ampere() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../modelDescription");
        let u2 = Units::from_model_description_file(&root.join("UdeSmcController.xml")).unwrap();
        assert_eq!(u2.of("e_hat[1]"), UnitOf::Declared("A"));
        assert_eq!(u2.of("e_hat[2]"), UnitOf::Declared("A/s"));
        assert_eq!(u2.of("y"), UnitOf::Declared("rad"));
        assert_eq!(u2.of("sigma"), UnitOf::None);
        let u3 =
            Units::from_model_description_file(&root.join("fmi3/UdeSmcController.xml")).unwrap();
        assert_eq!(u3.of("u"), UnitOf::Declared("A"));
        // one unit for the whole array, and e_hat's elements differ (A, A/s, ..): none
        assert_eq!(u3.of("e_hat[1]"), UnitOf::None);
    }
}
