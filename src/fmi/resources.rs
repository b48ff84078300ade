//! The importer's `fmuResourceLocation`: a `file:` URI of the unzipped `resources/` folder.
//!
//! Importers write it the way the FMI standard and RFC 8089 do, which differs by platform:
//! - Unix: `file:///tmp/x/resources`, `file:/tmp/x/resources`, `file://localhost/tmp/x`;
//! - Windows: a drive letter after the slash, `file:///C:/Users/a%20b/resources`,
//!   `file:/C:/…`, `file://localhost/C:/…` (some tools write `C|` for `C:`), or a UNC share
//!   `file://server/share/…`.
//!
//! Percent-escapes are decoded in every form. [`resource_path`] parses for either platform,
//! so both are tested wherever the tests run; [`resources_from_uri`] uses the platform the
//! library was built for.

use std::path::PathBuf;

/// The two path conventions a resource URI can be turned into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Platform {
    /// `/`-rooted paths.
    Unix,
    /// Drive letters and UNC shares, `\` separators.
    Windows,
}

impl Platform {
    /// The platform this library was built for.
    pub const fn current() -> Platform {
        if cfg!(windows) {
            Platform::Windows
        } else {
            Platform::Unix
        }
    }
}

/// The resources folder named by `uri`, as a path of the platform the library runs on.
pub fn resources_from_uri(uri: &str) -> Result<PathBuf, String> {
    resource_path(uri, Platform::current()).map(PathBuf::from)
}

/// The path that `uri` names on `platform`, or why it names none.
pub fn resource_path(uri: &str, platform: Platform) -> Result<String, String> {
    let scheme_end = uri
        .find(':')
        .filter(|&i| uri[..i].eq_ignore_ascii_case("file"))
        .ok_or_else(|| format!("fmuResourceLocation {uri:?} is not a file: URI"))?;
    let rest = &uri[scheme_end + 1..];
    let (host, path) = match rest.strip_prefix("//") {
        // An authority follows: empty or localhost for this machine, else a server's name.
        Some(after) => {
            let slash = after.find('/').unwrap_or(after.len());
            let (host, path) = after.split_at(slash);
            let local = host.is_empty() || host.eq_ignore_ascii_case("localhost");
            (if local { None } else { Some(host) }, path)
        }
        None => (None, rest),
    };
    if !path.starts_with('/') {
        return Err(format!(
            "fmuResourceLocation {uri:?} is not an absolute path"
        ));
    }
    let decoded = percent_decode(path)
        .ok_or_else(|| format!("fmuResourceLocation {uri:?} has a bad %-escape"))?;
    match platform {
        Platform::Unix => match host {
            None => Ok(decoded),
            Some(host) => Err(format!(
                "fmuResourceLocation {uri:?} names host {host:?}; only local files are supported"
            )),
        },
        Platform::Windows => {
            let host = host
                .map(|h| {
                    percent_decode(h)
                        .ok_or_else(|| format!("fmuResourceLocation {uri:?} has a bad %-escape"))
                })
                .transpose()?;
            Ok(windows_path(host.as_deref(), &decoded))
        }
    }
}

/// `/C:/a/b` → `C:\a\b` (also `/C|/a/b`); `//server` + `/share/a` → `\\server\share\a`; any
/// other absolute path keeps its form with `\` separators (the root of the current drive).
fn windows_path(host: Option<&str>, path: &str) -> String {
    let backslashed = |text: &str| text.replace('/', "\\");
    if let Some(host) = host {
        return format!("\\\\{host}{}", backslashed(path));
    }
    let bytes = path.as_bytes();
    let drive = bytes.len() >= 3
        && bytes[1].is_ascii_alphabetic()
        && (bytes[2] == b':' || bytes[2] == b'|')
        && (bytes.len() == 3 || bytes[3] == b'/');
    if drive {
        let letter = char::from(bytes[1]);
        let tail = &path[3..];
        let tail = if tail.is_empty() { "/" } else { tail };
        format!("{letter}:{}", backslashed(tail))
    } else {
        backslashed(path)
    }
}

fn percent_decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            if !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return None;
            }
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

#[cfg(test)]
mod tests {
    use super::Platform::{Unix, Windows};
    use super::*;

    #[test]
    fn decodes_the_unix_forms_importers_pass() {
        let unix = |uri| resource_path(uri, Unix);
        assert_eq!(
            unix("file:///tmp/a%20b/resources").unwrap(),
            "/tmp/a b/resources"
        );
        assert_eq!(unix("file:/tmp/x").unwrap(), "/tmp/x");
        assert_eq!(unix("file://localhost/tmp/x").unwrap(), "/tmp/x");
        assert_eq!(unix("FILE:///tmp/x").unwrap(), "/tmp/x");
        assert_eq!(unix("file:///tmp/%C3%A9").unwrap(), "/tmp/é");
        assert!(unix("http://x/y").is_err());
        assert!(unix("file://server/share").unwrap_err().contains("server"));
        assert!(unix("file:///tmp/%zz").is_err());
        assert!(unix("file:///tmp/%+1").is_err());
        assert!(unix("file:///tmp/%4").is_err());
        assert!(unix("file:relative").is_err());
        assert!(unix("").is_err());
    }

    #[test]
    fn decodes_the_windows_forms_importers_pass() {
        let windows = |uri| resource_path(uri, Windows);
        let expected = r"C:\Users\a b\AppData\Local\Temp\fmu\resources";
        for uri in [
            "file:///C:/Users/a%20b/AppData/Local/Temp/fmu/resources",
            "file:/C:/Users/a%20b/AppData/Local/Temp/fmu/resources",
            "file://localhost/C:/Users/a%20b/AppData/Local/Temp/fmu/resources",
            "file:///C|/Users/a%20b/AppData/Local/Temp/fmu/resources",
            "file:///C%3A/Users/a%20b/AppData/Local/Temp/fmu/resources",
        ] {
            assert_eq!(windows(uri).unwrap(), expected, "{uri}");
        }
        assert_eq!(windows("file:///d:/").unwrap(), r"d:\");
        assert_eq!(windows("file:///Z:").unwrap(), r"Z:\");
        assert_eq!(
            windows("file:///Z:/tmp/%C3%A9/resources").unwrap(),
            r"Z:\tmp\é\resources"
        );
        assert_eq!(
            windows("file://server/share/models/resources").unwrap(),
            r"\\server\share\models\resources"
        );
        // Not a drive: the root of the current drive.
        assert_eq!(windows("file:///tmp/x").unwrap(), r"\tmp\x");
        assert_eq!(windows("file:///CD:/x").unwrap(), r"\CD:\x");
        assert!(windows("file:C:/x").is_err());
        assert!(windows("file:///C:/%zz").is_err());
    }

    #[test]
    fn the_platform_form_is_the_one_this_build_uses() {
        let uri = "file:///C:/x/resources";
        let path = resources_from_uri(uri).unwrap();
        if cfg!(windows) {
            assert_eq!(path, PathBuf::from(r"C:\x\resources"));
        } else {
            assert_eq!(path, PathBuf::from("/C:/x/resources"));
        }
    }
}
