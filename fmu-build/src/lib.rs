//! `fmu-build`: builds and packages the udesmc FMUs.
//!
//! - [`xml`]: `modelDescription.xml` from a [`fmi_layer::ModelDescription`];
//! - [`doc`]: the generated `documentation/index.html`;
//! - [`fmi3`], [`xml3`]: the FMI 3.0 FMUs and their `modelDescription.xml`;
//! - [`package`]: the `.fmu` zip archive, written atomically;
//! - [`cargo`]: the native release build of the two cdylibs and where they land;
//! - [`platform`]: the platforms built for and their folders in FMI 2.0 and 3.0 FMUs;
//! - [`toolchain`]: how each platform is built here (std, linker), or what is missing;
//! - [`portable`]: cargo-zigbuild and zig from PyPI (Linux glibc 2.17, macOS);
//! - [`binary`]: the checks of every built binary (exports, imports, glibc, macOS);
//! - [`universal`]: FMI 2.0's universal `darwin64` binary;
//! - [`inspect`]: `--inspect`, the same checks on the binaries of a built FMU;
//! - [`glibc`]: which glibc a built library needs;
//! - [`lsref`]: the reference results inside each FMU (FMI-LS-REF);
//! - [`controller`], [`plant`]: the two models' packaging APIs;
//! - [`run`]: the command-line driver used by `main`.

pub mod binary;
pub mod cargo;
pub mod controller;
pub mod doc;
pub mod fmi3;
pub mod glibc;
pub mod inspect;
pub mod lsref;
pub mod package;
pub mod plant;
pub mod platform;
pub mod portable;
pub mod run;
pub mod toolchain;
pub mod universal;
pub mod xml;
pub mod xml3;
