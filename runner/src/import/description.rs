//! One variable table for both FMI versions, read from the parsed
//! `modelDescription.xml`: the declared variables ([`Variable`], what the controller's
//! tuning and `--set` address) and the scalars ([`Var`], what the plant's ports, the
//! batch master's parameters and traces address).
//!
//! FMI 2.0 has only scalars: a [`Var`] is a variable and its [`Var::vr`] its value
//! reference. FMI 3.0 has arrays: they are presented as FMI 2.0 presents its scalars, one
//! element at a time (`name[i]`, `name[i,j]`: 1-based, row-major, the names
//! `cosim.py::variables3` gives), and the [`Var::vr`] of a scalar is its index in the
//! table of slots, which knows the variable's value reference, its number of elements
//! and the element's position (`Slot`). Arrays of variable size cannot be used (no
//! scalar, [`Description::not_a_scalar`] says why).
//!
//! Types: Real / Float64 is [`VarType::Real`], Integer / Int32 [`VarType::Integer`],
//! Boolean [`VarType::Boolean`], every other type [`VarType::Other`]. Causality is FMI
//! 2.0's; FMI 3.0's `structuralParameter` (settable only in configuration mode, which
//! the runner does not use) and `dependent` count as `local`.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use fmi::fmi2::schema::{Causality, Fmi2ModelDescription, ScalarVariableElement, Variability};
use fmi::fmi3::schema::{Causality as C3, Dimension, Fmi3ModelDescription, Variable as V3};

/// The type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// FMI 2.0 `Real`, FMI 3.0 `Float64` (f64).
    Real,
    /// FMI 2.0 `Integer`, FMI 3.0 `Int32` (i32).
    Integer,
    /// `Boolean`.
    Boolean,
    /// Any other type (String, Enumeration; FMI 3.0's other numeric types, Binary,
    /// Clock): not settable through the runner.
    Other,
}

/// One declared variable of the model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Name in `modelDescription.xml`.
    pub name: String,
    /// Its FMI value reference.
    pub vr: u32,
    /// Its type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// `variability="tunable"`: may be set during the run (the live scope's tuning).
    pub tunable: bool,
    /// Number of values: 1 for a scalar, the product of the dimensions of an FMI 3.0
    /// array of fixed size; `None` for an array of variable size.
    pub len: Option<usize>,
}

/// One scalar: an FMI 2.0 variable, or a scalar FMI 3.0 variable, or one element of an
/// FMI 3.0 array.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// The FMI 2.0-style name (`z[1]` for the first element of the FMI 3.0 array `z`).
    pub name: String,
    /// What the instance's scalar calls take: the value reference (FMI 2.0), the index
    /// of its slot (FMI 3.0).
    pub vr: u32,
    /// Its type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
}

/// Where an FMI 3.0 scalar is: its variable and its position in it.
#[derive(Debug, Clone)]
pub(crate) struct Slot {
    /// The variable's value reference.
    pub(crate) vr: u32,
    /// Number of elements of the variable (1: a scalar).
    pub(crate) len: usize,
    /// This element's row-major position (0 for a scalar).
    pub(crate) index: usize,
    /// The FMI 2.0-style name (`z[1]`), for messages.
    pub(crate) name: String,
    /// The variable's name (`z`), for messages.
    pub(crate) base: String,
}

/// The variable table of one FMU.
#[derive(Debug)]
pub struct Description {
    version: u8,
    variables: Vec<Variable>,
    scalars: Vec<Var>,
    by_name: HashMap<String, usize>,
    /// FMI 3.0: one per scalar; FMI 2.0: empty (a scalar is its value reference).
    pub(crate) slots: Arc<[Slot]>,
    /// FMI 3.0 arrays: name -> (number of elements, the name of the first element).
    arrays: HashMap<String, (usize, String)>,
    /// Variables that cannot be used at all (arrays of variable size): name -> why.
    unusable: HashMap<String, String>,
}

impl Description {
    /// The table of an FMI 2.0 description.
    pub(crate) fn fmi2(md: &Fmi2ModelDescription) -> Self {
        let mut variables = Vec::new();
        let mut scalars = Vec::new();
        for v in &md.model_variables.variables {
            let ty = match v.elem {
                ScalarVariableElement::Real(_) => VarType::Real,
                ScalarVariableElement::Integer(_) => VarType::Integer,
                ScalarVariableElement::Boolean(_) => VarType::Boolean,
                _ => VarType::Other,
            };
            variables.push(Variable {
                name: v.name.clone(),
                vr: v.value_reference,
                ty,
                causality: v.causality.clone(),
                tunable: v.variability == Some(Variability::Tunable),
                len: Some(1),
            });
            scalars.push(Var {
                name: v.name.clone(),
                vr: v.value_reference,
                ty,
                causality: v.causality.clone(),
            });
        }
        Self::new(
            2,
            variables,
            scalars,
            Vec::new(),
            HashMap::new(),
            HashMap::new(),
        )
    }

    /// The table of an FMI 3.0 description (`path` names the FMU in the reasons an
    /// array cannot be used).
    pub(crate) fn fmi3(md: &Fmi3ModelDescription, path: &Path) -> Self {
        let mut variables = Vec::new();
        let mut scalars = Vec::new();
        let mut slots = Vec::new();
        let mut arrays = HashMap::new();
        let mut unusable = HashMap::new();
        for v in &md.model_variables.variables {
            let a = abstract_of(v);
            let ty = match v {
                V3::Float64(_) => VarType::Real,
                V3::Int32(_) => VarType::Integer,
                V3::Boolean(_) => VarType::Boolean,
                _ => VarType::Other,
            };
            let causality = match a.causality() {
                C3::Parameter => Causality::Parameter,
                C3::CalculatedParameter => Causality::CalculatedParameter,
                C3::Input => Causality::Input,
                C3::Output => Causality::Output,
                C3::Independent => Causality::Independent,
                C3::Local | C3::Dependent | C3::StructuralParameter => Causality::Local,
            };
            let dims = dimensions(v);
            let shape: Option<Vec<usize>> = dims
                .iter()
                .map(|d| d.as_fixed().map(|n| n as usize))
                .collect();
            variables.push(Variable {
                name: a.name().to_string(),
                vr: a.value_reference(),
                ty,
                causality: causality.clone(),
                tunable: a.variability() == fmi::fmi3::schema::Variability::Tunable,
                len: shape.as_ref().map(|s| s.iter().product()),
            });
            let Some(shape) = shape else {
                unusable.insert(
                    a.name().to_string(),
                    format!(
                        "`{}` of {} is an FMI 3 array of variable size (not supported)",
                        a.name(),
                        path.display()
                    ),
                );
                continue;
            };
            let len: usize = shape.iter().product();
            let mut push = |name: String, index: usize| {
                scalars.push(Var {
                    name: name.clone(),
                    vr: slots.len() as u32,
                    ty,
                    causality: causality.clone(),
                });
                slots.push(Slot {
                    vr: a.value_reference(),
                    len: if shape.is_empty() { 1 } else { len },
                    index,
                    name,
                    base: a.name().to_string(),
                });
            };
            if shape.is_empty() {
                push(a.name().to_string(), 0);
                continue;
            }
            // every element, row-major, 1-based indices
            let mut idx = vec![0usize; shape.len()];
            for k in 0..len {
                let name = format!(
                    "{}[{}]",
                    a.name(),
                    idx.iter()
                        .map(|i| (i + 1).to_string())
                        .collect::<Vec<_>>()
                        .join(",")
                );
                if k == 0 {
                    arrays.insert(a.name().to_string(), (len, name.clone()));
                }
                push(name, k);
                for j in (0..shape.len()).rev() {
                    idx[j] += 1;
                    if idx[j] < shape[j] {
                        break;
                    }
                    idx[j] = 0;
                }
            }
            if len == 0 {
                arrays.insert(a.name().to_string(), (0, String::new()));
            }
        }
        Self::new(3, variables, scalars, slots, arrays, unusable)
    }

    fn new(
        version: u8,
        variables: Vec<Variable>,
        scalars: Vec<Var>,
        slots: Vec<Slot>,
        arrays: HashMap<String, (usize, String)>,
        unusable: HashMap<String, String>,
    ) -> Self {
        let by_name = scalars
            .iter()
            .enumerate()
            .map(|(i, v)| (v.name.clone(), i))
            .collect();
        Description {
            version,
            variables,
            scalars,
            by_name,
            slots: slots.into(),
            arrays,
            unusable,
        }
    }

    /// Every declared variable, in modelDescription order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Every scalar (FMI 3.0: array elements one by one), in modelDescription order.
    pub fn scalars(&self) -> &[Var] {
        &self.scalars
    }

    /// The scalar called `name` (`z[1]` for an element of the FMI 3.0 array `z`).
    pub fn var(&self, name: &str) -> Option<&Var> {
        self.by_name.get(name).map(|&i| &self.scalars[i])
    }

    /// Why `name` is not a scalar the runner can use (it names an FMI 3.0 array, or
    /// one of variable size), if that is the case; `path` names the FMU.
    pub fn not_a_scalar(&self, name: &str, path: &Path) -> Option<String> {
        if let Some(why) = self.unusable.get(name) {
            return Some(why.clone());
        }
        self.arrays.get(name).map(|(len, first)| {
            format!(
                "`{name}` of {} is an FMI 3 array of {len} values; name one element (e.g. `{first}`)",
                path.display()
            )
        })
    }

    /// If the scalar `var` is an element of an FMI 3.0 array: the array's name and
    /// size (such an element can be read, not set).
    pub fn array_of(&self, var: &Var) -> Option<(&str, usize)> {
        self.slots
            .get(var.vr as usize)
            .filter(|s| s.len != 1)
            .map(|s| (s.base.as_str(), s.len))
    }

    /// The names of the scalars of the declared variable `v`, in order: its own name
    /// (FMI 2.0, an FMI 3.0 scalar), its elements' (`x_hat[1]`, ...: an FMI 3.0 array).
    pub fn element_names(&self, v: &Variable) -> Vec<String> {
        if self.version == 2 {
            return vec![v.name.clone()];
        }
        self.slots
            .iter()
            .filter(|s| s.vr == v.vr && s.base == v.name)
            .map(|s| s.name.clone())
            .collect()
    }

    /// The version's name of a type, for messages (`Real` / `Float64`, ...).
    fn type_name(&self, ty: VarType) -> &'static str {
        match (self.version, ty) {
            (2, VarType::Real) => "Real",
            (2, VarType::Integer) => "Integer",
            (2, VarType::Boolean) => "Boolean",
            (2, VarType::Other) => "String or Enumeration",
            (_, VarType::Real) => "Float64",
            (_, VarType::Integer) => "Int32",
            (_, VarType::Boolean) => "Boolean",
            (_, VarType::Other) => "non-Float64",
        }
    }

    /// The Real (FMI 3.0: Float64) scalar `name` of causality `causality`, or a message
    /// naming what the FMU at `path` has instead (`what` says what the variable is for,
    /// e.g. `--plant-input`).
    pub fn port(
        &self,
        name: &str,
        causality: Causality,
        what: &str,
        path: &Path,
    ) -> Result<u32, String> {
        if let Some(why) = self.not_a_scalar(name, path) {
            return Err(format!("{what} `{name}`: {why}"));
        }
        let real = self.type_name(VarType::Real);
        match self.var(name) {
            Some(v) if v.ty == VarType::Real && v.causality == causality => Ok(v.vr),
            Some(v) => {
                let ty = self.type_name(v.ty);
                let article = if ty.starts_with(['I', 'a', 'e', 'i', 'o', 'u']) {
                    "an"
                } else {
                    "a"
                };
                Err(format!(
                    "{what} `{name}` of {}: it is {article} {ty} {:?} variable, not a {real} {causality:?}",
                    path.display(),
                    v.causality
                ))
            }
            None => {
                let have: Vec<&str> = self
                    .scalars
                    .iter()
                    .filter(|v| v.ty == VarType::Real && v.causality == causality)
                    .map(|v| v.name.as_str())
                    .collect();
                Err(format!(
                    "{what} `{name}`: {} has no such variable; its {real} {causality:?} variables are: {}",
                    path.display(),
                    if have.is_empty() {
                        "(none)".to_string()
                    } else {
                        have.join(", ")
                    }
                ))
            }
        }
    }
}

/// The attributes every FMI 3.0 variable has.
fn abstract_of(v: &V3) -> &dyn fmi::fmi3::schema::AbstractVariableTrait {
    match v {
        V3::Int8(x) => x,
        V3::UInt8(x) => x,
        V3::Int16(x) => x,
        V3::UInt16(x) => x,
        V3::Int32(x) => x,
        V3::UInt32(x) => x,
        V3::Int64(x) => x,
        V3::UInt64(x) => x,
        V3::Float32(x) => x,
        V3::Float64(x) => x,
        V3::Boolean(x) => x,
        V3::String(x) => x,
        V3::Binary(x) => x,
        V3::Clock(x) => x,
    }
}

/// The dimensions of an FMI 3.0 variable (a Clock has none).
fn dimensions(v: &V3) -> &[Dimension] {
    use fmi::fmi3::schema::ArrayableVariableTrait as _;
    match v {
        V3::Int8(x) => x.dimensions(),
        V3::UInt8(x) => x.dimensions(),
        V3::Int16(x) => x.dimensions(),
        V3::UInt16(x) => x.dimensions(),
        V3::Int32(x) => x.dimensions(),
        V3::UInt32(x) => x.dimensions(),
        V3::Int64(x) => x.dimensions(),
        V3::UInt64(x) => x.dimensions(),
        V3::Float32(x) => x.dimensions(),
        V3::Float64(x) => x.dimensions(),
        V3::Boolean(x) => x.dimensions(),
        V3::String(x) => x.dimensions(),
        V3::Binary(x) => x.dimensions(),
        V3::Clock(_) => &[],
    }
}
