//! Writing a command's output: `--out` of every subcommand, and `lario verify`'s files.
//!
//! What is at the path decides how it is written, and nothing lario does not own is clobbered:
//! - **nothing**: a new regular file, with the mode a shell's `>` gives (0666 less the umask);
//! - **a regular file**: replaced whole. The new content goes to a temporary file in the same
//!   folder, synced, given the old file's mode, owner and group, and renamed over it, so a
//!   reader, or a run killed half-way, sees the previous file or the whole new one. Refused,
//!   with the previous file untouched, when the process could not have written the file in
//!   place (it cannot open it for writing: a read-only file, or one in a folder it may write
//!   but that it may not), when the file has more than one hard link (a replacement would leave
//!   the other names with the old content), and when the replacement could not be given the
//!   file's owner and group (a process other than root writing someone else's file);
//! - **a symbolic link**: followed (through up to [`MAX_LINKS`] links); its target is written
//!   by these rules and the link stays a link. A link to nothing creates its target, as `>` does;
//! - **a character device or a FIFO**: written through, as `>` does: `/dev/null` takes the
//!   output, `/dev/full` is a write error, a FIFO feeds its reader. Such a write is not atomic.
//!   A FIFO that no process reads is refused at once instead of waiting for a reader;
//! - **a folder, a block device, a socket**: refused.
//!
//! The temporary file has no name while it is written (`O_TMPFILE`, where the filesystem has
//! it), so no kill leaves one behind; it is named `.<name>.<pid>.<n>.tmp` only to be renamed,
//! or throughout where there is no `O_TMPFILE`, and that name is removed on a write error and,
//! by [`super::interrupt`], on SIGINT, SIGTERM and SIGHUP. A write past a file-size limit is
//! EFBIG, reported like any write error.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The most symbolic links followed to the file an output names (Linux's own limit, ELOOP).
pub const MAX_LINKS: usize = 40;

/// Why an output was not written. The message starts with "cannot write".
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The write failed (the file system's error).
    #[error("cannot write {target}: {source}")]
    Io {
        /// The path, and the file a link led to.
        target: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// What is at the path is not for lario to write (see the module documentation).
    #[error("cannot write {target}: {reason}")]
    Refused {
        /// The path, and the file a link led to.
        target: String,
        /// Why.
        reason: String,
    },
    /// Standard output is closed or failed.
    #[error("cannot write to standard output: {0}")]
    StandardOutput(String),
}

/// How [`write_file`] wrote its output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    /// A new regular file.
    Created,
    /// A regular file replaced whole.
    Replaced,
    /// Written through to a character device or a FIFO.
    WrittenThrough,
}

/// Writes `bytes` to `out` by the rules of the module documentation, or to standard output.
pub fn write_output(out: Option<&Path>, bytes: &[u8]) -> Result<(), OutputError> {
    match out {
        Some(path) => write_file(path, bytes).map(|_| ()),
        None => write_standard_output(bytes),
    }
}

/// Writes `bytes` to standard output; a closed or broken standard output is an error, never a
/// silent success.
pub fn write_standard_output(bytes: &[u8]) -> Result<(), OutputError> {
    if !standard_output_is_open() {
        return Err(OutputError::StandardOutput("it is closed".into()));
    }
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(bytes)
        .and_then(|()| stdout.flush())
        .map_err(|e| OutputError::StandardOutput(e.to_string()))
}

/// Whether standard output was open when the process started. A closed descriptor 1 is not
/// seen as closed here: Rust's runtime opens `/dev/null` read-write on a closed standard
/// descriptor at start-up, so writes would vanish and the command would exit 0 with no output.
/// That descriptor is recognised as `/dev/null` open for reading and writing, which a shell's
/// `>/dev/null` (write-only) is not.
fn standard_output_is_open() -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        // SAFETY: F_GETFL on a descriptor number reads its flags and touches no memory.
        let flags = unsafe { libc::fcntl(1, libc::F_GETFL) };
        if flags == -1 {
            return false;
        }
        if flags & libc::O_ACCMODE != libc::O_RDWR {
            return true;
        }
        let (Ok(fd1), Ok(null)) = (
            std::fs::metadata("/proc/self/fd/1").or_else(|_| std::fs::metadata("/dev/stdout")),
            std::fs::metadata("/dev/null"),
        ) else {
            return true;
        };
        !(fd1.rdev() == null.rdev() && fd1.dev() == null.dev() && fd1.ino() == null.ino())
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// How the replacement of a regular file is held while it is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TemporaryFile {
    /// Without a name (`O_TMPFILE`) where the filesystem allows, else [`TemporaryFile::Named`]:
    /// the default.
    #[default]
    Unnamed,
    /// Under a registered temporary name from the start (what a filesystem without
    /// `O_TMPFILE` gets; selectable to test that path).
    Named,
}

/// Writes `bytes` to the file at `path` by the rules of the module documentation.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<Written, OutputError> {
    write_file_with(path, bytes, TemporaryFile::default())
}

/// [`write_file`] with the [`TemporaryFile`] of a replacement chosen.
pub fn write_file_with(
    path: &Path,
    bytes: &[u8],
    temporary: TemporaryFile,
) -> Result<Written, OutputError> {
    if path.file_name().is_none() {
        return Err(OutputError::Refused {
            target: path.display().to_string(),
            reason: "it names no file".into(),
        });
    }
    let target = resolve_links(path).map_err(|source| OutputError::Io {
        target: path.display().to_string(),
        source,
    })?;
    let label = if target == path {
        path.display().to_string()
    } else {
        format!(
            "{} (the target of the link {})",
            target.display(),
            path.display()
        )
    };
    let io = |source: std::io::Error| OutputError::Io {
        target: label.clone(),
        source,
    };
    let refuse = |reason: String| OutputError::Refused {
        target: label.clone(),
        reason,
    };
    if target.file_name().is_none() {
        return Err(refuse("the link leads to a name that is no file".into()));
    }
    let existing = match std::fs::metadata(&target) {
        Ok(metadata) => Some(metadata),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(e) => return Err(io(e)),
    };
    let Some(existing) = existing else {
        return platform::replace(&target, bytes, None, temporary)
            .map(|()| Written::Created)
            .map_err(|e| e.labelled(&label));
    };
    let kind = existing.file_type();
    if kind.is_dir() {
        return Err(refuse("it is a folder".into()));
    }
    if kind.is_file() {
        return platform::replace(&target, bytes, Some(&existing), temporary)
            .map(|()| Written::Replaced)
            .map_err(|e| e.labelled(&label));
    }
    platform::write_special(&target, bytes, &existing)
        .map(|()| Written::WrittenThrough)
        .map_err(|e| e.labelled(&label))
}

/// The file that `path` leads to: `path` itself unless it is a symbolic link, else the end of
/// the chain of links (which may not exist yet). Relative links are read from their folder.
fn resolve_links(path: &Path) -> std::io::Result<PathBuf> {
    let mut current = path.to_path_buf();
    for _ in 0..=MAX_LINKS {
        match std::fs::symlink_metadata(&current) {
            Ok(metadata) if metadata.file_type().is_symlink() => {
                let link = std::fs::read_link(&current)?;
                current = if link.is_absolute() {
                    link
                } else {
                    current.parent().unwrap_or(Path::new("")).join(link)
                };
            }
            Ok(_) => return Ok(current),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(current),
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other(format!(
        "more than {MAX_LINKS} symbolic links lead to the file"
    )))
}

/// The folder of `path`, `.` for a bare file name.
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A failure inside the platform's writer, labelled by [`write_file`].
enum Failure {
    Io(std::io::Error),
    Refused(String),
}

impl From<std::io::Error> for Failure {
    fn from(e: std::io::Error) -> Self {
        Failure::Io(e)
    }
}

impl Failure {
    fn labelled(self, label: &str) -> OutputError {
        match self {
            Failure::Io(source) => OutputError::Io {
                target: label.to_string(),
                source,
            },
            Failure::Refused(reason) => OutputError::Refused {
                target: label.to_string(),
                reason,
            },
        }
    }
}

/// A name for a temporary file beside `base` in `folder`, the `attempt`-th: hidden, with the
/// process id and a number unique within the process (a name left by a killed process with
/// the same id is skipped by the exclusive create).
fn temporary_name(folder: &Path, base: &std::ffi::OsStr, attempt: u32) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut stem = base.to_string_lossy().into_owned();
    // A file name may have 255 bytes; the temporary name adds about 30.
    while stem.len() > 200 {
        stem.pop();
    }
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    folder.join(format!(
        ".{stem}.{}.{n}{}.tmp",
        std::process::id(),
        if attempt == 0 {
            String::new()
        } else {
            format!("-{attempt}")
        }
    ))
}

#[cfg(unix)]
mod platform {
    use std::fs::{File, Metadata, OpenOptions};
    use std::io::Write;
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
    use std::path::{Path, PathBuf};

    use super::{folder_of, temporary_name, Failure, TemporaryFile};
    use crate::cli_io::interrupt::{self, Registration};

    /// Opens `path` for writing without creating or truncating it, and without waiting (a FIFO
    /// with no reader is ENXIO, not a wait) or becoming the controlling terminal.
    fn open_in_place(path: &Path) -> std::io::Result<File> {
        OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
            .open(path)
    }

    /// A character device or a FIFO, written through; anything else refused.
    pub(super) fn write_special(
        path: &Path,
        bytes: &[u8],
        metadata: &Metadata,
    ) -> Result<(), Failure> {
        let kind = metadata.file_type();
        let fifo = kind.is_fifo();
        if !(fifo || kind.is_char_device()) {
            return Err(Failure::Refused(format!(
                "it is a {}; lario writes regular files, character devices and FIFOs",
                if kind.is_block_device() {
                    "block device"
                } else if kind.is_socket() {
                    "socket"
                } else {
                    "special file"
                }
            )));
        }
        let mut file = open_in_place(path).map_err(|e| {
            if fifo && e.raw_os_error() == Some(libc::ENXIO) {
                Failure::Refused("it is a FIFO that no process is reading".into())
            } else {
                Failure::Io(e)
            }
        })?;
        let opened = file.metadata()?;
        if (opened.dev(), opened.ino()) != (metadata.dev(), metadata.ino()) {
            return Err(Failure::Refused("it changed while lario opened it".into()));
        }
        // Blocking writes from here: a slow reader is waited for, as by any writer.
        // SAFETY: F_GETFL/F_SETFL on an open descriptor.
        unsafe {
            let flags = libc::fcntl(file.as_raw_fd(), libc::F_GETFL);
            if flags == -1
                || libc::fcntl(file.as_raw_fd(), libc::F_SETFL, flags & !libc::O_NONBLOCK) == -1
            {
                return Err(std::io::Error::last_os_error().into());
            }
        }
        file.write_all(bytes)?;
        file.flush()?;
        Ok(())
    }

    /// Writes `bytes` as the new content of the regular file `path` (`existing` its metadata,
    /// `None` when there is no file yet), through a temporary file renamed over it.
    pub(super) fn replace(
        path: &Path,
        bytes: &[u8],
        existing: Option<&Metadata>,
        kind: TemporaryFile,
    ) -> Result<(), Failure> {
        let folder = folder_of(path);
        let base = path.file_name().unwrap_or_default();
        if let Some(metadata) = existing {
            check_replaceable(path, metadata)?;
        }
        // A new file gets 0666 less the umask, as from `>`; a replacement starts private and
        // gets the old file's mode once its owner is set.
        let mode = if existing.is_some() { 0o600 } else { 0o666 };
        let mut temporary = Temporary::create(&folder, base, mode, kind)?;
        if let Some(metadata) = existing {
            temporary.take_owner_and_mode(metadata)?;
        }
        temporary.file.write_all(bytes)?;
        temporary.file.sync_all()?;
        temporary.publish(path)?;
        // The rename itself is durable once the folder is synced; a failure here loses nothing
        // that a crash would not, so it is not an error.
        if let Ok(folder) = File::open(&folder) {
            let _ = folder.sync_all();
        }
        Ok(())
    }

    /// Refuses a file that a replacement would clobber: one with other hard links, or one the
    /// process could not have written in place.
    fn check_replaceable(path: &Path, metadata: &Metadata) -> Result<(), Failure> {
        if metadata.nlink() > 1 {
            return Err(Failure::Refused(format!(
                "it has {} hard links, and a replacement would leave the other names with the \
                 previous content (remove it first, or write elsewhere)",
                metadata.nlink()
            )));
        }
        let probe = open_in_place(path)?;
        let opened = probe.metadata()?;
        if (opened.dev(), opened.ino()) != (metadata.dev(), metadata.ino()) {
            return Err(Failure::Refused("it changed while lario opened it".into()));
        }
        Ok(())
    }

    /// The file being written: unnamed (`O_TMPFILE`) or, where the filesystem cannot, under a
    /// registered temporary name; removed when dropped unpublished.
    struct Temporary {
        file: File,
        folder: PathBuf,
        base: std::ffi::OsString,
        /// The temporary name and its registration, when the file has one.
        named: Option<(PathBuf, Registration)>,
    }

    impl Temporary {
        fn create(
            folder: &Path,
            base: &std::ffi::OsStr,
            mode: u32,
            kind: TemporaryFile,
        ) -> std::io::Result<Self> {
            let unnamed = || -> std::io::Result<File> {
                if kind == TemporaryFile::Named {
                    return Err(std::io::Error::from(std::io::ErrorKind::Unsupported));
                }
                #[cfg(any(target_os = "linux", target_os = "android"))]
                {
                    OpenOptions::new()
                        .write(true)
                        .custom_flags(libc::O_TMPFILE)
                        .mode(mode)
                        .open(folder)
                }
                #[cfg(not(any(target_os = "linux", target_os = "android")))]
                {
                    Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
                }
            };
            let (file, named) = match unnamed() {
                Ok(file) => (file, None),
                Err(_) => {
                    let (path, registration, file) = create_named(folder, base, mode)?;
                    (file, Some((path, registration)))
                }
            };
            Ok(Temporary {
                file,
                folder: folder.to_path_buf(),
                base: base.to_os_string(),
                named,
            })
        }

        /// Gives the file the owner, group and mode of `metadata`, or refuses when the owner
        /// and group cannot be given.
        fn take_owner_and_mode(&self, metadata: &Metadata) -> Result<(), Failure> {
            let own = self.file.metadata()?;
            let fd = self.file.as_raw_fd();
            if (own.uid(), own.gid()) != (metadata.uid(), metadata.gid()) {
                // SAFETY: fchown on an open descriptor.
                if unsafe { libc::fchown(fd, metadata.uid(), metadata.gid()) } != 0 {
                    let error = std::io::Error::last_os_error();
                    return Err(match error.raw_os_error() {
                        Some(libc::EPERM) => Failure::Refused(format!(
                            "it belongs to user {} and group {}, which a file this process \
                             writes cannot be given (remove it first, or write elsewhere)",
                            metadata.uid(),
                            metadata.gid()
                        )),
                        _ => Failure::Io(error),
                    });
                }
            }
            // After the owner: changing it clears the set-user-ID and set-group-ID bits.
            // SAFETY: fchmod on an open descriptor.
            if unsafe { libc::fchmod(fd, (metadata.mode() & 0o7777) as libc::mode_t) } != 0 {
                return Err(std::io::Error::last_os_error().into());
            }
            Ok(())
        }

        /// Renames the file over `path`, naming it first if it has no name.
        fn publish(mut self, path: &Path) -> std::io::Result<()> {
            let (temporary, _registration) = match self.named.take() {
                Some(named) => named,
                None => self.link_unnamed()?,
            };
            std::fs::rename(&temporary, path).inspect_err(|_| {
                let _ = std::fs::remove_file(&temporary);
            })
        }

        /// Gives the unnamed file a registered temporary name.
        fn link_unnamed(&self) -> std::io::Result<(PathBuf, Registration)> {
            use std::os::unix::ffi::OsStrExt;
            let fd_path =
                std::ffi::CString::new(format!("/proc/self/fd/{}", self.file.as_raw_fd()))
                    .map_err(std::io::Error::other)?;
            for attempt in 0..100 {
                let path = temporary_name(&self.folder, &self.base, attempt);
                let name = std::ffi::CString::new(path.as_os_str().as_bytes())
                    .map_err(std::io::Error::other)?;
                let registration = interrupt::register(&path);
                // SAFETY: live C strings. The /proc link works for every user; AT_EMPTY_PATH
                // (for a process with CAP_DAC_READ_SEARCH) where /proc is not mounted.
                let linked = unsafe {
                    libc::linkat(
                        libc::AT_FDCWD,
                        fd_path.as_ptr(),
                        libc::AT_FDCWD,
                        name.as_ptr(),
                        libc::AT_SYMLINK_FOLLOW,
                    ) == 0
                        || libc::linkat(
                            self.file.as_raw_fd(),
                            c"".as_ptr(),
                            libc::AT_FDCWD,
                            name.as_ptr(),
                            libc::AT_EMPTY_PATH,
                        ) == 0
                };
                if linked {
                    return Ok((path, registration));
                }
                let error = std::io::Error::last_os_error();
                if error.kind() != std::io::ErrorKind::AlreadyExists {
                    return Err(error);
                }
            }
            Err(std::io::Error::from(std::io::ErrorKind::AlreadyExists))
        }
    }

    impl Drop for Temporary {
        fn drop(&mut self) {
            if let Some((path, _registration)) = self.named.take() {
                let _ = std::fs::remove_file(path);
            }
        }
    }

    /// Creates a file under a fresh temporary name in `folder`, the name registered before the
    /// file exists (see [`interrupt::register`]).
    fn create_named(
        folder: &Path,
        base: &std::ffi::OsStr,
        mode: u32,
    ) -> std::io::Result<(PathBuf, Registration, File)> {
        for attempt in 0..100 {
            let path = temporary_name(folder, base, attempt);
            let registration = interrupt::register(&path);
            match OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(mode)
                .open(&path)
            {
                Ok(file) => return Ok((path, registration, file)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
        Err(std::io::Error::from(std::io::ErrorKind::AlreadyExists))
    }

    /// A named temporary file in `folder`, dropped unpublished; returns the name it had.
    #[cfg(test)]
    pub(super) fn drop_a_named_temporary(folder: &Path) -> std::io::Result<PathBuf> {
        let base = std::ffi::OsStr::new("x");
        let (path, registration, file) = create_named(folder, base, 0o600)?;
        assert!(path.exists());
        drop(Temporary {
            file,
            folder: folder.to_path_buf(),
            base: base.to_os_string(),
            named: Some((path.clone(), registration)),
        });
        Ok(path)
    }
}

#[cfg(not(unix))]
mod platform {
    use std::fs::{Metadata, OpenOptions};
    use std::io::Write;
    use std::path::Path;

    use super::{folder_of, temporary_name, Failure, TemporaryFile};

    /// Only regular files are written elsewhere than on Unix.
    pub(super) fn write_special(_: &Path, _: &[u8], _: &Metadata) -> Result<(), Failure> {
        Err(Failure::Refused("it is not a regular file".into()))
    }

    /// A temporary file in the same folder, renamed over `path`; removed on failure.
    pub(super) fn replace(
        path: &Path,
        bytes: &[u8],
        existing: Option<&Metadata>,
        _: TemporaryFile,
    ) -> Result<(), Failure> {
        if existing.is_some_and(|m| m.permissions().readonly()) {
            return Err(Failure::Refused("it is read-only".into()));
        }
        let base = path.file_name().unwrap_or_default();
        let temporary = temporary_name(&folder_of(path), base, 0);
        let written = (|| {
            let mut file = OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temporary)?;
            file.write_all(bytes)?;
            file.sync_all()?;
            drop(file);
            std::fs::rename(&temporary, path)
        })();
        written.map_err(|e| {
            let _ = std::fs::remove_file(&temporary);
            Failure::Io(e)
        })
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("lario-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_new_file_is_created_and_an_old_one_replaced_keeping_its_mode() {
        let dir = scratch("replace");
        let path = dir.join("out.json");
        assert_eq!(write_file(&path, b"first").unwrap(), Written::Created);
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        let inode = std::fs::metadata(&path).unwrap().ino();
        assert_eq!(write_file(&path, b"second").unwrap(), Written::Replaced);
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        let metadata = std::fs::metadata(&path).unwrap();
        assert_eq!(metadata.mode() & 0o7777, 0o640);
        assert_ne!(
            metadata.ino(),
            inode,
            "replaced by a rename, not rewritten in place"
        );
        assert_eq!(names(&dir), ["out.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_named_temporary_replaces_the_file_as_well_and_leaves_nothing() {
        let dir = scratch("named-replace");
        let path = dir.join("out.json");
        std::fs::write(&path, "old").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        let written = write_file_with(&path, b"new", TemporaryFile::Named).unwrap();
        assert_eq!(written, Written::Replaced);
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::metadata(&path).unwrap().mode() & 0o7777, 0o600);
        assert_eq!(names(&dir), ["out.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_link_chain_writes_its_target_and_a_dangling_link_creates_it() {
        let dir = scratch("links");
        std::fs::write(dir.join("real.json"), "old").unwrap();
        std::os::unix::fs::symlink("real.json", dir.join("one")).unwrap();
        std::os::unix::fs::symlink(dir.join("one"), dir.join("two")).unwrap();
        write_file(&dir.join("two"), b"new").unwrap();
        assert_eq!(std::fs::read(dir.join("real.json")).unwrap(), b"new");
        for link in ["one", "two"] {
            let kind = std::fs::symlink_metadata(dir.join(link))
                .unwrap()
                .file_type();
            assert!(kind.is_symlink(), "{link} is no longer a link");
        }
        std::os::unix::fs::symlink("missing.json", dir.join("dangling")).unwrap();
        assert_eq!(
            write_file(&dir.join("dangling"), b"made").unwrap(),
            Written::Created
        );
        assert_eq!(std::fs::read(dir.join("missing.json")).unwrap(), b"made");
        std::os::unix::fs::symlink("loop", dir.join("loop")).unwrap();
        let error = write_file(&dir.join("loop"), b"x").unwrap_err().to_string();
        assert!(error.contains("symbolic links"), "{error}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_hard_linked_file_a_folder_and_no_file_name_are_refused() {
        let dir = scratch("refused");
        std::fs::write(dir.join("a.json"), "old").unwrap();
        std::fs::hard_link(dir.join("a.json"), dir.join("b.json")).unwrap();
        let error = write_file(&dir.join("a.json"), b"new")
            .unwrap_err()
            .to_string();
        assert!(error.contains("2 hard links"), "{error}");
        assert_eq!(std::fs::read(dir.join("b.json")).unwrap(), b"old");
        let error = write_file(&dir, b"x").unwrap_err().to_string();
        assert!(error.contains("folder"), "{error}");
        let error = write_file(Path::new(""), b"x").unwrap_err().to_string();
        assert!(error.contains("names no file"), "{error}");
        assert_eq!(names(&dir), ["a.json", "b.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_fifo_without_a_reader_is_refused_at_once_and_one_with_a_reader_is_written_through() {
        let dir = scratch("fifo");
        let fifo = dir.join("fifo");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a live C string.
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        let error = write_file(&fifo, b"x").unwrap_err().to_string();
        assert!(error.contains("no process is reading"), "{error}");
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        // The reader's open waits for a writer, and ours fails until the reader is there.
        let started = std::time::Instant::now();
        let written = loop {
            match write_file(&fifo, b"through the fifo") {
                Ok(written) => break written,
                Err(_) if started.elapsed().as_secs() < 10 => {
                    std::thread::sleep(std::time::Duration::from_millis(5))
                }
                Err(e) => panic!("{e}"),
            }
        };
        assert_eq!(written, Written::WrittenThrough);
        assert_eq!(reader.join().unwrap(), b"through the fifo");
        assert!(std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_named_temporary_is_removed_when_dropped() {
        let dir = scratch("named");
        let path = platform::drop_a_named_temporary(&dir).unwrap();
        assert!(!path.exists(), "the temporary outlived its drop");
        assert_eq!(names(&dir), Vec::<String>::new());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
