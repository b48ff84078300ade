//! The importer's `fmuResourceLocation`: a `file:` URI of the unzipped `resources/` folder.

use std::path::PathBuf;

/// Decodes a `file:` URI (`file:///abs/path`, `file://localhost/abs/path` or `file:/abs/path`)
/// with percent-escapes into a path.
pub fn resources_from_uri(uri: &str) -> Result<PathBuf, String> {
    let rest = uri
        .strip_prefix("file:")
        .ok_or_else(|| format!("fmuResourceLocation {uri:?} is not a file: URI"))?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        // An authority follows: empty or localhost, then the absolute path.
        let slash = after.find('/').unwrap_or(after.len());
        let (host, path) = after.split_at(slash);
        if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
            return Err(format!(
                "fmuResourceLocation {uri:?} names host {host:?}; only local files are supported"
            ));
        }
        path
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!(
            "fmuResourceLocation {uri:?} is not an absolute path"
        ));
    }
    let decoded = percent_decode(path)
        .ok_or_else(|| format!("fmuResourceLocation {uri:?} has a bad %-escape"))?;
    Ok(PathBuf::from(decoded))
}

fn percent_decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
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
    use super::*;

    #[test]
    fn decodes_the_forms_importers_pass() {
        assert_eq!(
            resources_from_uri("file:///tmp/a%20b/resources").unwrap(),
            PathBuf::from("/tmp/a b/resources")
        );
        assert_eq!(
            resources_from_uri("file:/tmp/x").unwrap(),
            PathBuf::from("/tmp/x")
        );
        assert_eq!(
            resources_from_uri("file://localhost/tmp/x").unwrap(),
            PathBuf::from("/tmp/x")
        );
        assert_eq!(
            resources_from_uri("file:///tmp/%C3%A9").unwrap(),
            PathBuf::from("/tmp/é")
        );
        assert!(resources_from_uri("http://x/y").is_err());
        assert!(resources_from_uri("file://server/share").is_err());
        assert!(resources_from_uri("file:///tmp/%zz").is_err());
        assert!(resources_from_uri("file:relative").is_err());
    }
}
