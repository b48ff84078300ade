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
//!
//! **One rule for both standards.** The location is absolute and names a folder: FMI 2.0's
//! `fmuResourceLocation` as a `file:` URI ([`resources_from_uri`]), FMI 3.0's `resourcePath`
//! as an absolute file-system path, or a `file:` URI decoded the same way
//! ([`resources_from_path`]). A relative path or URI is refused at instantiation, in both: the
//! standards pass absolute locations, and resolving a relative one against the importer's
//! working directory would make the FMU read whatever files lie there. A location that is no
//! folder is refused too.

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

/// The resources folder named by `uri` (FMI 2.0's `fmuResourceLocation`), as a path of the
/// platform the library runs on: an absolute `file:` URI of a folder.
pub fn resources_from_uri(uri: &str) -> Result<PathBuf, String> {
    let dir = PathBuf::from(resource_path(uri, Platform::current())?);
    if dir.is_dir() {
        Ok(dir)
    } else {
        Err(format!(
            "fmuResourceLocation {} is not a folder",
            crate::text::echo(uri)
        ))
    }
}

/// The resources folder named by FMI 3.0's `resourcePath`: an absolute path of a folder (a
/// trailing separator is usual), or a `file:` URI as FMI 2.0 passes it. A relative path is
/// refused (see the module documentation).
pub fn resources_from_path(path: &str) -> Result<PathBuf, String> {
    if path
        .get(..5)
        .is_some_and(|scheme| scheme.eq_ignore_ascii_case("file:"))
    {
        return resources_from_uri(path)
            .map_err(|e| e.replace("fmuResourceLocation", "resourcePath"));
    }
    let dir = PathBuf::from(path);
    if !dir.is_absolute() {
        return Err(format!(
            "resourcePath {} is a relative path: FMI 3.0 passes the absolute path of the \
             resources folder, and a relative one is not resolved against the working directory",
            crate::text::echo(path)
        ));
    }
    if dir.is_dir() {
        Ok(dir)
    } else {
        Err(format!(
            "resourcePath {} is not a folder",
            crate::text::echo(path)
        ))
    }
}

/// The path that `uri` names on `platform`, or why it names none.
pub fn resource_path(uri: &str, platform: Platform) -> Result<String, String> {
    let scheme_end = uri
        .find(':')
        .filter(|&i| uri[..i].eq_ignore_ascii_case("file"))
        .ok_or_else(|| {
            format!(
                "fmuResourceLocation {} is not a file: URI",
                crate::text::echo(uri)
            )
        })?;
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
            "fmuResourceLocation {} is not an absolute path",
            crate::text::echo(uri)
        ));
    }
    let decoded = percent_decode(path).ok_or_else(|| {
        format!(
            "fmuResourceLocation {} has a bad %-escape",
            crate::text::echo(uri)
        )
    })?;
    match platform {
        Platform::Unix => match host {
            None => Ok(decoded),
            Some(host) => Err(format!(
                "fmuResourceLocation {} names host {host:?}; only local files are supported",
                crate::text::echo(uri)
            )),
        },
        Platform::Windows => {
            let host = host
                .map(|h| {
                    percent_decode(h).ok_or_else(|| {
                        format!(
                            "fmuResourceLocation {} has a bad %-escape",
                            crate::text::echo(uri)
                        )
                    })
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
        let path = resource_path(uri, Platform::current()).unwrap();
        if cfg!(windows) {
            assert_eq!(path, r"C:\x\resources");
        } else {
            assert_eq!(path, "/C:/x/resources");
        }
    }

    #[test]
    fn both_standards_take_an_absolute_folder_and_refuse_a_relative_one() {
        let dir = std::env::temp_dir();
        let uri = format!("file://{}", dir.display());
        assert_eq!(resources_from_uri(&uri).unwrap(), dir);
        assert_eq!(resources_from_path(dir.to_str().unwrap()).unwrap(), dir);
        assert_eq!(resources_from_path(&uri).unwrap(), dir);
        for relative in ["resources", "./resources/", "../x"] {
            let err = resources_from_path(relative).unwrap_err();
            assert!(err.contains("is a relative path"), "{err}");
        }
        for relative in ["file:resources", "file:./resources"] {
            assert!(resources_from_uri(relative)
                .unwrap_err()
                .contains("not an absolute path"));
            assert!(resources_from_path(relative)
                .unwrap_err()
                .contains("resourcePath"));
        }
        let missing = dir.join("lario-no-such-folder");
        assert!(resources_from_path(missing.to_str().unwrap())
            .unwrap_err()
            .contains("is not a folder"));
        assert!(resources_from_uri(&format!("file://{}", missing.display()))
            .unwrap_err()
            .contains("is not a folder"));
    }
}
