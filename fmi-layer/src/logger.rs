//! The layer's logger, for every FMI version: the log categories, per-category
//! filtering, and the model-facing [`Log`] trait. The host's callback itself is a
//! `Sink` (crate-private) that each FMI version's `abi` module implements (FMI 2:
//! `fmi2CallbackLogger`, FMI 3: `fmi3LogMessageCallback`), so this module knows no C ABI.
//!
//! The one difference between the versions is whether errors are filtered
//! (`Errors`): FMI 2.0 forwards every error and fatal error to the host; FMI 3.0
//! (section 2.3.1) says the callback "must only be called for log categories that were
//! enabled", and with `loggingOn = fmi3False` not at all, so `logStatusError` must be
//! enabled (it is, with `loggingOn = fmi3True`) for the reasons of an `fmi3Error` to
//! reach the host.

use std::ffi::{CStr, CString};

use crate::model::Log;

/// The severity of a message; each FMI version's [`Sink`] maps it to its status code
/// (`fmi2OK`, `fmi2Warning`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Level {
    /// An informational message (`fmi2OK` in FMI 2).
    Ok,
    /// A warning (`fmi2Warning`).
    Warning,
    /// An error (`fmi2Error`).
    Error,
    /// A fatal error (`fmi2Fatal`).
    Fatal,
}

/// Where the messages of one instance go: the host's logger callback.
pub(crate) trait Sink {
    /// Whether the host gave a logger (when not, nothing is formatted).
    fn present(&self) -> bool;
    /// Pass one message to the host.
    fn emit(&self, instance_name: &CStr, level: Level, category: &CStr, message: &CStr);
}

/// Category of warnings (`fmi2Warning`), filtered.
pub const LOG_STATUS_WARNING: &str = "logStatusWarning";
/// Category of errors (`fmi2Error`); errors are always logged.
pub const LOG_STATUS_ERROR: &str = "logStatusError";
/// Category of fatal errors (`fmi2Fatal`); always logged.
pub const LOG_STATUS_FATAL: &str = "logStatusFatal";
/// Enabling this category enables every category.
pub const LOG_ALL: &str = "logAll";

/// The standard categories every FMU of the layer supports, as
/// `(name, description)`; a model may list them in its
/// [`ModelDescription::log_categories`](crate::ModelDescription::log_categories)
/// (see [`with_standard_log_categories`]) so that `modelDescription.xml` declares them.
pub const STANDARD_LOG_CATEGORIES: [(&str, &str); 4] = [
    (LOG_STATUS_WARNING, "Warnings (fmi2Warning)"),
    (LOG_STATUS_ERROR, "Errors (fmi2Error); always logged"),
    (LOG_STATUS_FATAL, "Fatal errors (fmi2Fatal); always logged"),
    (LOG_ALL, "All messages of every category"),
];

/// The standard categories followed by the model's own ones (deduplicated by name),
/// ready for [`ModelDescription::log_categories`](crate::ModelDescription::log_categories).
pub fn with_standard_log_categories(own: &[(&str, &str)]) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = STANDARD_LOG_CATEGORIES
        .iter()
        .map(|(n, d)| (n.to_string(), d.to_string()))
        .collect();
    for (n, d) in own {
        if !v.iter().any(|(m, _)| m == n) {
            v.push((n.to_string(), d.to_string()));
        }
    }
    v
}

struct Category {
    name: String,
    c_name: CString,
    enabled: bool,
}

/// The declared log categories of one instance and which are enabled: the filtering
/// that every FMI version's logger shares (`fmi2SetDebugLogging`, `fmi3SetDebugLogging`).
pub(crate) struct Categories {
    list: Vec<Category>,
    /// Fast path: `false` when no category is enabled.
    any_enabled: bool,
}

impl Categories {
    /// The categories `names`, all set to `enabled`.
    pub(crate) fn new<'a>(names: impl IntoIterator<Item = &'a str>, enabled: bool) -> Self {
        let mut c = Categories {
            list: Vec::new(),
            any_enabled: false,
        };
        for n in names {
            c.add(n, enabled);
        }
        c
    }

    /// Declare a category, unless it exists already.
    pub(crate) fn add(&mut self, name: &str, enabled: bool) {
        if !self.knows(name) {
            self.list.push(Category {
                name: name.to_string(),
                c_name: c_string(name),
                enabled,
            });
        }
        self.refresh();
    }

    fn refresh(&mut self) {
        self.any_enabled = self.list.iter().any(|c| c.enabled);
    }

    /// Whether `name` is a declared category.
    fn knows(&self, name: &str) -> bool {
        self.list.iter().any(|c| c.name == name)
    }

    /// Names of all declared categories.
    fn names(&self) -> String {
        self.list
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Set every category.
    pub(crate) fn set_all(&mut self, on: bool) {
        for c in &mut self.list {
            c.enabled = on;
        }
        self.refresh();
    }

    /// `fmi2SetDebugLogging` / `fmi3SetDebugLogging` with a non-empty list: every name
    /// must be a declared category (`None`: a NULL or non-UTF-8 string), checked for all
    /// before any is set, so a refused call changes nothing.
    pub(crate) fn set_listed(&mut self, names: &[Option<&str>], on: bool) -> Result<(), String> {
        for (i, c) in names.iter().enumerate() {
            match c {
                None => return Err(format!("categories[{i}] is NULL or not UTF-8")),
                Some(c) if !self.knows(c) => {
                    return Err(format!(
                        "unknown log category '{c}' (known: {})",
                        self.names()
                    ));
                }
                Some(_) => {}
            }
        }
        for c in &mut self.list {
            if names.iter().flatten().any(|n| *n == c.name) {
                c.enabled = on;
            }
        }
        self.refresh();
        Ok(())
    }

    /// Whether messages of `category` are forwarded.
    #[inline]
    pub(crate) fn enabled(&self, category: &str) -> bool {
        self.any_enabled
            && self
                .list
                .iter()
                .any(|c| c.enabled && (c.name == category || c.name == LOG_ALL))
    }

    /// The declared category's C name, if declared.
    fn c_name(&self, category: &str) -> Option<&CStr> {
        self.list
            .iter()
            .find(|c| c.name == category)
            .map(|c| c.c_name.as_c_str())
    }
}

/// Whether errors and fatal errors pass the category filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Errors {
    /// Always forwarded (FMI 2.0).
    Always,
    /// Forwarded when their category (`logStatusError`, `logStatusFatal`) or `logAll`
    /// is enabled (FMI 3.0).
    Filtered,
}

/// Logger of one instance.
pub(crate) struct Logger {
    raw: Box<dyn Sink>,
    instance_name: CString,
    categories: Categories,
    errors: Errors,
}

/// A C string from arbitrary text (interior NULs become `?`).
pub(crate) fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "?")).expect("no NUL left")
}

impl Logger {
    /// A logger with the standard categories, all set to `logging_on`.
    pub(crate) fn new(
        raw: impl Sink + 'static,
        instance_name: &str,
        logging_on: bool,
        errors: Errors,
    ) -> Self {
        Logger {
            raw: Box::new(raw),
            instance_name: c_string(instance_name),
            categories: Categories::new(STANDARD_LOG_CATEGORIES.map(|(n, _)| n), logging_on),
            errors,
        }
    }

    /// Declare a (model) category, unless it exists already.
    pub(crate) fn add_category(&mut self, name: &str, enabled: bool) {
        self.categories.add(name, enabled);
    }

    /// Set every category.
    pub(crate) fn set_all(&mut self, on: bool) {
        self.categories.set_all(on);
    }

    /// Set the listed categories ([`Categories::set_listed`]).
    pub(crate) fn set_listed(&mut self, names: &[Option<&str>], on: bool) -> Result<(), String> {
        self.categories.set_listed(names, on)
    }

    /// Whether messages of `category` are forwarded.
    #[inline]
    pub(crate) fn enabled(&self, category: &str) -> bool {
        self.categories.enabled(category)
    }

    fn emit(&self, level: Level, category: &str, message: &str) {
        if !self.raw.present() {
            return;
        }
        let owned;
        let cat = match self.categories.c_name(category) {
            Some(c) => c,
            None => {
                owned = c_string(category);
                owned.as_c_str()
            }
        };
        self.raw
            .emit(&self.instance_name, level, cat, &c_string(message));
    }

    /// An error or fatal error, filtered as [`Errors`] says.
    fn emit_error(&self, level: Level, category: &str, message: &str) {
        if self.errors == Errors::Always || self.enabled(category) {
            self.emit(level, category, message);
        }
    }

    /// Log an error (`fmi*Error`, `logStatusError`).
    pub(crate) fn error(&self, message: &str) {
        self.emit_error(Level::Error, LOG_STATUS_ERROR, message);
    }

    /// Log a fatal error (`fmi*Fatal`, `logStatusFatal`).
    pub(crate) fn fatal(&self, message: &str) {
        self.emit_error(Level::Fatal, LOG_STATUS_FATAL, message);
    }
}

impl Log for Logger {
    fn info(&self, category: &str, message: &str) {
        if self.enabled(category) {
            self.emit(Level::Ok, category, message);
        }
    }

    fn warning(&self, message: &str) {
        if self.enabled(LOG_STATUS_WARNING) {
            self.emit(Level::Warning, LOG_STATUS_WARNING, message);
        }
    }

    fn enabled(&self, category: &str) -> bool {
        Logger::enabled(self, category) && self.raw.present()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    struct Rec(Arc<Mutex<Vec<(Level, String)>>>);
    impl Sink for Rec {
        fn present(&self) -> bool {
            true
        }
        fn emit(&self, _name: &CStr, level: Level, category: &CStr, _message: &CStr) {
            let c = category.to_string_lossy().into_owned();
            self.0.lock().unwrap().push((level, c));
        }
    }

    #[test]
    fn filtered_errors_follow_the_categories_and_unfiltered_always_pass() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let mut l = Logger::new(Rec(seen.clone()), "i", false, Errors::Filtered);
        l.add_category("logDesign", false);
        l.error("e");
        l.info("logDesign", "i");
        assert!(
            seen.lock().unwrap().is_empty(),
            "loggingOn = false: nothing"
        );
        l.set_listed(&[Some(LOG_STATUS_ERROR)], true).unwrap();
        l.error("e");
        l.info("logDesign", "i");
        assert_eq!(
            *seen.lock().unwrap(),
            vec![(Level::Error, LOG_STATUS_ERROR.to_string())]
        );
        l.set_listed(&[Some(LOG_ALL)], true).unwrap();
        l.info("logDesign", "i");
        assert_eq!(seen.lock().unwrap().len(), 2);

        let seen = Arc::new(Mutex::new(Vec::new()));
        let l = Logger::new(Rec(seen.clone()), "i", false, Errors::Always);
        l.error("e");
        l.fatal("f");
        l.warning("w");
        assert_eq!(
            *seen.lock().unwrap(),
            vec![
                (Level::Error, LOG_STATUS_ERROR.to_string()),
                (Level::Fatal, LOG_STATUS_FATAL.to_string())
            ]
        );
    }
}
