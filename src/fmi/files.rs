//! The files a model reads from its FMU's `resources/` folder, named by String parameters: a
//! name is resolved inside that folder and may not leave it, only a regular file is opened,
//! and at most [`MAX_RESOURCE_FILE_BYTES`] of it are read. Errors name the parameter and the
//! file, never the file's content.
//!
//! No parameter of lario's models allows a file outside `resources/`: a master that wants
//! other data puts it into the unzipped FMU's `resources/` folder (as `fmu-build` does), so a
//! file name can never reach `/proc`, a device or another user's files.

use std::fs::File;
use std::io::Read;
use std::path::{Component, Path, PathBuf};

/// The largest resource file read, in bytes. The biggest bundled table, the hourly inflow of
/// 1946–2010 if it were bundled, is about 20 MB; a file past this cap is refused rather than
/// read into memory (a device such as `/dev/zero` never ends).
pub const MAX_RESOURCE_FILE_BYTES: u64 = 64 * 1024 * 1024;

/// The path of `name` inside `dir`, checked: a relative name without `..`, which after
/// resolving symbolic links still lies inside `dir`. `parameter` labels the errors.
pub fn confine(dir: &Path, parameter: &str, name: &str) -> Result<PathBuf, String> {
    let refuse = |why: &str| format!("parameter {parameter} = {}: {why}", crate::text::echo(name));
    if name.is_empty() {
        return Err(refuse("empty file name; name a file in resources/"));
    }
    if name.contains('\0') {
        return Err(refuse("the file name contains a NUL character"));
    }
    let relative = Path::new(name);
    // `is_absolute` alone would let `\\server\share` or `C:x` through on Windows; any root or
    // prefix component is refused on every platform.
    if name.starts_with('/') || name.starts_with('\\') || relative.has_root() {
        return Err(refuse(
            "an absolute path is not accepted; name a file in resources/",
        ));
    }
    for component in relative.components() {
        match component {
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => {
                return Err(refuse("`..` is not accepted; name a file in resources/"));
            }
            Component::RootDir | Component::Prefix(_) => {
                return Err(refuse(
                    "an absolute path is not accepted; name a file in resources/",
                ));
            }
        }
    }
    let joined = dir.join(relative);
    // A symbolic link inside resources/ could still point out of it: compare the resolved
    // paths. A file that does not exist has no resolved path; that is reported by name.
    let resolved = joined.canonicalize().map_err(|e| {
        format!(
            "parameter {parameter}: cannot read {}: {e}",
            joined.display()
        )
    })?;
    let root = dir
        .canonicalize()
        .map_err(|e| format!("the resources folder {} cannot be read: {e}", dir.display()))?;
    if !resolved.starts_with(&root) {
        return Err(refuse("it resolves to a file outside resources/"));
    }
    Ok(resolved)
}

/// Reads the UTF-8 text of the regular file at `path`, at most [`MAX_RESOURCE_FILE_BYTES`].
/// A FIFO, a device, a socket or a folder is refused without blocking: the file is opened
/// non-blocking and checked by its own handle, so it cannot be swapped between check and read.
pub fn read_regular_text(path: &Path, parameter: &str) -> Result<String, String> {
    let label = |why: String| format!("parameter {parameter}: {}: {why}", path.display());
    let metadata = std::fs::metadata(path).map_err(|e| label(format!("cannot read: {e}")))?;
    if !metadata.is_file() {
        return Err(label("not a regular file".into()));
    }
    let file = open_nonblocking(path).map_err(|e| label(format!("cannot read: {e}")))?;
    let metadata = file
        .metadata()
        .map_err(|e| label(format!("cannot read: {e}")))?;
    if !metadata.is_file() {
        return Err(label("not a regular file".into()));
    }
    if metadata.len() > MAX_RESOURCE_FILE_BYTES {
        return Err(label(format!(
            "{} bytes, more than the {MAX_RESOURCE_FILE_BYTES} bytes a resource file may have",
            metadata.len()
        )));
    }
    let mut bytes = Vec::new();
    // Fallible: a failed reservation is an error message, not an abort of the importer.
    bytes
        .try_reserve_exact(metadata.len() as usize)
        .map_err(|_| label("no memory to read it".into()))?;
    // The length was checked, but a file can grow while it is read: never read past the cap.
    file.take(MAX_RESOURCE_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| label(format!("cannot read: {e}")))?;
    if bytes.len() as u64 > MAX_RESOURCE_FILE_BYTES {
        return Err(label(format!(
            "more than the {MAX_RESOURCE_FILE_BYTES} bytes a resource file may have"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        label(format!(
            "not UTF-8 text (the first bad byte is at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(unix)]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer for ever.
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
}

#[cfg(not(unix))]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    File::open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder under the system's temporary folder, removed when dropped.
    struct Folder(PathBuf);
    impl Folder {
        fn path(&self) -> &Path {
            &self.0
        }
    }
    impl Drop for Folder {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn folder() -> Folder {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let dir = Folder(std::env::temp_dir().join(format!(
            "lario-files-{}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        )));
        std::fs::create_dir_all(dir.path()).unwrap();
        std::fs::write(dir.path().join("ok.csv"), "a\n1\n").unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        std::fs::write(dir.path().join("sub/inner.txt"), "x").unwrap();
        dir
    }

    #[test]
    fn names_inside_resources_resolve() {
        let dir = folder();
        assert!(confine(dir.path(), "p", "ok.csv").is_ok());
        assert!(confine(dir.path(), "p", "./sub/inner.txt").is_ok());
    }

    #[test]
    fn absolute_parent_and_empty_names_are_refused_with_the_parameter_name() {
        let dir = folder();
        for name in [
            "/etc/passwd",
            "../ok.csv",
            "sub/../../x",
            "",
            "\\\\server\\x",
            "/proc/self/environ",
        ] {
            let err = confine(dir.path(), "history_file", name).unwrap_err();
            assert!(err.contains("history_file"), "{name}: {err}");
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_out_of_resources_is_refused() {
        let dir = folder();
        std::os::unix::fs::symlink("/etc/hostname", dir.path().join("link")).unwrap();
        let err = confine(dir.path(), "p", "link").unwrap_err();
        assert!(err.contains("outside resources/"), "{err}");
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_and_a_device_are_refused_without_blocking() {
        let dir = folder();
        let fifo = dir.path().join("fifo");
        let status = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(status.success());
        let err = read_regular_text(&fifo, "p").unwrap_err();
        assert!(err.contains("not a regular file"), "{err}");
        let err = read_regular_text(Path::new("/dev/zero"), "p").unwrap_err();
        assert!(err.contains("not a regular file"), "{err}");
    }

    #[test]
    fn content_is_never_echoed() {
        let dir = folder();
        let path = dir.path().join("bin");
        std::fs::write(&path, b"SECRET=\xff\xfe").unwrap();
        let err = read_regular_text(&path, "p").unwrap_err();
        assert!(
            err.contains("not UTF-8") && !err.contains("SECRET"),
            "{err}"
        );
    }
}
