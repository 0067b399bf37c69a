//! `fmuResourceLocation` (a `file:` URI, RFC 8089, or a plain absolute path) to a
//! local path.

use std::ffi::CStr;
use std::path::{Path, PathBuf};

/// The resources folder named by `fmi2Instantiate`'s `fmuResourceLocation`.
///
/// FMI 2.0 asks for a `file:` URI ([`file_uri_to_path`]); some hosts pass a plain
/// absolute path instead, which is taken literally (no percent decoding; on Unix its
/// bytes need not be UTF-8). Anything else (another scheme, a relative path, an empty
/// string, a `file:` URI that [`file_uri_to_path`] refuses, a non-UTF-8 URI) is an
/// `Err` whose message names the location, so that the caller can refuse the
/// instantiation instead of going on without the resources.
pub fn resource_location_to_path(location: &CStr) -> Result<PathBuf, String> {
    let shown = location.to_string_lossy();
    let refuse = |why: &str| {
        Err(format!(
            "fmuResourceLocation '{shown}' {why}; expected a file: URI (file:///path/to/resources) or an absolute path"
        ))
    };
    let Ok(text) = location.to_str() else {
        return match plain_path_from_bytes(location.to_bytes()) {
            Some(p) => Ok(p),
            None => refuse("is not UTF-8 and not an absolute path"),
        };
    };
    if text
        .get(..5)
        .is_some_and(|s| s.eq_ignore_ascii_case("file:"))
    {
        return file_uri_to_path(text)
            .or_else(|e| refuse(&format!("is not a usable file: URI ({e})")));
    }
    if !text.is_empty() && Path::new(text).is_absolute() {
        return Ok(PathBuf::from(text));
    }
    refuse("is neither a file: URI nor an absolute path")
}

#[cfg(unix)]
fn plain_path_from_bytes(bytes: &[u8]) -> Option<PathBuf> {
    use std::os::unix::ffi::OsStrExt;
    let p = Path::new(std::ffi::OsStr::from_bytes(bytes));
    p.is_absolute().then(|| p.to_path_buf())
}

#[cfg(not(unix))]
fn plain_path_from_bytes(_bytes: &[u8]) -> Option<PathBuf> {
    None
}

/// Parse a `file:` URI into a local path.
///
/// Accepted forms: `file:///abs/path`, `file://localhost/abs/path`,
/// `file:/abs/path`; `%XX` escapes are decoded. On Windows `file:///C:/dir`
/// gives `C:\dir`, and a host names a UNC share (RFC 8089, appendix E.3):
/// `file://server/share/dir` gives `\\server\share\dir`. Anything else (another
/// scheme, a remote host on other platforms, a relative path, a bad escape, a
/// non-UTF-8 result on non-Unix platforms) is an `Err` with the reason.
pub fn file_uri_to_path(uri: &str) -> Result<PathBuf, String> {
    let rest = match uri.get(..5) {
        Some(s) if s.eq_ignore_ascii_case("file:") => &uri[5..],
        _ => return Err(format!("'{uri}' is not a file: URI")),
    };
    let path = if let Some(after) = rest.strip_prefix("//") {
        // Authority present: empty or "localhost" only.
        let slash = after.find('/').unwrap_or(after.len());
        let host = &after[..slash];
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return remote_host(uri, host, &after[slash..]);
        }
        &after[slash..]
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("'{uri}' does not hold an absolute path"));
    }
    // Drop query and fragment, which a file URI should not have anyway.
    let path = path.split(['?', '#']).next().unwrap_or("");
    let bytes = percent_decode(path).map_err(|e| format!("'{uri}': {e}"))?;
    bytes_to_path(bytes).map_err(|e| format!("'{uri}': {e}"))
}

/// `file://host/path`: a UNC path on Windows ([`unc_path`]).
#[cfg(windows)]
fn remote_host(uri: &str, host: &str, path: &str) -> Result<PathBuf, String> {
    unc_path(host, path)
        .map(PathBuf::from)
        .map_err(|e| format!("'{uri}': {e}"))
}

/// `file://host/path`: refused where no UNC paths exist.
#[cfg(not(windows))]
fn remote_host(uri: &str, host: &str, _path: &str) -> Result<PathBuf, String> {
    Err(format!("'{uri}' names a remote host '{host}'"))
}

/// The UNC path `\\host\share\dir` of `file://host/share/dir` (host and path
/// percent-decoded, `/` made `\`); the share must be named.
#[cfg(any(windows, test))]
fn unc_path(host: &str, path: &str) -> Result<String, String> {
    let path = path.split(['?', '#']).next().unwrap_or("");
    let decode = |s: &str| {
        String::from_utf8(percent_decode(s)?).map_err(|_| "decoded path is not UTF-8".to_string())
    };
    let (host, path) = (decode(host)?, decode(path)?);
    let share = path.trim_start_matches('/');
    if share.split('/').next().unwrap_or("").is_empty() {
        return Err(format!(
            "the UNC host '{host}' is not followed by a share name"
        ));
    }
    Ok(format!("\\\\{host}\\{}", share.replace('/', "\\")))
}

fn percent_decode(s: &str) -> Result<Vec<u8>, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("invalid percent escape at byte {i}"))?;
            if hex == 0 {
                return Err("percent escape %00 (NUL) in path".to_string());
            }
            out.push(hex);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Ok(out)
}

#[cfg(unix)]
fn bytes_to_path(bytes: Vec<u8>) -> Result<PathBuf, String> {
    use std::os::unix::ffi::OsStringExt;
    Ok(PathBuf::from(std::ffi::OsString::from_vec(bytes)))
}

#[cfg(not(unix))]
fn bytes_to_path(bytes: Vec<u8>) -> Result<PathBuf, String> {
    let s = String::from_utf8(bytes).map_err(|_| "decoded path is not UTF-8".to_string())?;
    #[cfg(windows)]
    {
        let b = s.as_bytes();
        if b.len() >= 3 && b[0] == b'/' && b[1].is_ascii_alphabetic() && b[2] == b':' {
            // the native form, as Windows and its users write it (C:\dir\res)
            return Ok(PathBuf::from(s[1..].replace('/', "\\")));
        }
    }
    Ok(PathBuf::from(s))
}

#[cfg(test)]
mod unc_tests {
    use super::*;

    #[test]
    fn unc_paths() {
        assert_eq!(
            unc_path("server", "/share/a%20b/%C3%A9/resources").unwrap(),
            r"\\server\share\a b\é\resources"
        );
        assert_eq!(unc_path("server", "/share/").unwrap(), r"\\server\share\");
        assert!(unc_path("server", "/").unwrap_err().contains("'server'"));
        assert!(unc_path("server", "").is_err());
        assert!(unc_path("server", "/share/%zz").is_err());
    }

    /// What a Windows host passes (run under wine: tests/python/test_cross_platform.py
    /// runs the same forms through the built DLLs).
    #[cfg(windows)]
    #[test]
    fn windows_forms() {
        let p = |s: &str| file_uri_to_path(s).unwrap();
        assert_eq!(p("file:///C:/a%20b/res"), PathBuf::from("C:/a b/res"));
        assert_eq!(p("file://localhost/Z:/%C3%A9/"), PathBuf::from("Z:/é/"));
        assert_eq!(
            p("file://server/share/a%20b/res"),
            PathBuf::from(r"\\server\share\a b\res")
        );
        assert!(file_uri_to_path("file://server/").is_err());
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn forms() {
        let p = PathBuf::from("/tmp/a b/res");
        assert_eq!(file_uri_to_path("file:///tmp/a%20b/res").unwrap(), p);
        assert_eq!(file_uri_to_path("file:/tmp/a%20b/res").unwrap(), p);
        assert_eq!(
            file_uri_to_path("FILE://localhost/tmp/a%20b/res").unwrap(),
            p
        );
        assert_eq!(
            file_uri_to_path("file:///tmp/%C3%A9/").unwrap(),
            PathBuf::from("/tmp/é/")
        );
        assert!(file_uri_to_path("http://x/y").is_err());
        assert!(file_uri_to_path("file://server/share").is_err());
        assert!(file_uri_to_path("file:relative").is_err());
        assert!(file_uri_to_path("file:///bad%2").is_err());
        assert!(file_uri_to_path("file:///bad%zz").is_err());
        assert!(file_uri_to_path("file:///nul%00").is_err());
        assert!(file_uri_to_path("/tmp/plain").is_err());
    }

    fn location(s: &[u8]) -> Result<PathBuf, String> {
        resource_location_to_path(&std::ffi::CString::new(s).unwrap())
    }

    #[test]
    fn resource_locations() {
        assert_eq!(
            location(b"file:///tmp/a%20b"),
            Ok(PathBuf::from("/tmp/a b"))
        );
        // a plain path is literal: "%20" stays, non-UTF-8 bytes are kept
        assert_eq!(location(b"/tmp/a%20b"), Ok(PathBuf::from("/tmp/a%20b")));
        assert_eq!(location(b"/tmp/a b/"), Ok(PathBuf::from("/tmp/a b/")));
        {
            use std::os::unix::ffi::OsStrExt;
            assert_eq!(
                location(b"/tmp/\xff"),
                Ok(PathBuf::from(std::ffi::OsStr::from_bytes(b"/tmp/\xff")))
            );
        }
        for bad in [
            &b"relative/res"[..],
            b"",
            b"http://host/x",
            b"file://server/share",
            b"file:///bad%zz",
            b"file:///\xff",
            b"res\xff",
        ] {
            let e = location(bad).unwrap_err();
            let shown = String::from_utf8_lossy(bad);
            assert!(e.contains(&format!("fmuResourceLocation '{shown}'")), "{e}");
        }
        assert!(
            location(b"file://server/share")
                .unwrap_err()
                .contains("remote host")
        );
    }
}
