//! The flexible-joint plant and its FMU (work in progress).
