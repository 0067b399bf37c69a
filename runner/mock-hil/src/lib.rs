//! Mock HIL (in progress).
