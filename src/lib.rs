//! udesmc: the observer-based sliding-mode controller of the paper (work in progress).
