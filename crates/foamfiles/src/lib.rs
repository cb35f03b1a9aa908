//! How foamflow's and foamreplay's commands write their output files:
//! - an existing file is refused unless forced;
//! - nothing but a regular file is ever replaced, forced or not (not a symbolic link, a device
//!   such as `/dev/null`, a directory or a pipe);
//! - a file is made under a temporary name in its own directory and put in place when it is
//!   finished, so that no half-written file is ever left under the name the user asked for;
//! - one writer per name: a second process writing the same output is refused ([`OutputLock`]).
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an output file cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}", exists_message(.0))]
    Exists(PathBuf),
    #[error("`{}` exists and is {}, not a regular file: it is never replaced, even with --force", .0.display(), .1)]
    NotRegular(PathBuf, &'static str),
    #[error(
        "`{}` is being written by another process (it holds the lock `{}`): wait for it to end, or write elsewhere",
        .0.display(),
        .1.display()
    )]
    Busy(PathBuf, PathBuf),
    #[error("cannot lock `{}`", .0.display())]
    Lock(PathBuf, #[source] std::io::Error),
    #[error("`{}` is not a file name", .0.display())]
    NotAFileName(PathBuf),
    #[error("cannot create the temporary file `{}`", .0.display())]
    CreateTemporary(PathBuf, #[source] std::io::Error),
    #[error("cannot write `{}`", .0.display())]
    Write(PathBuf, #[source] std::io::Error),
    #[error("cannot rename `{}`", .0.display())]
    Rename(PathBuf, #[source] std::io::Error),
    #[error("cannot rename `{}` to `{}`", .0.display(), .1.display())]
    Replace(PathBuf, PathBuf, #[source] std::io::Error),
}

/// The message for an output file that exists and may not be overwritten.
pub fn exists_message(path: &Path) -> String {
    format!("`{}` exists; use --force to overwrite it", path.display())
}

/// Refuse an existing `path` unless `force`, and anything at `path` that is not a regular file
/// even with `force`: checked early, before a long computation (the file is created without
/// clobbering later all the same).
pub fn refuse_existing(path: &Path, force: bool) -> Result<(), OutputError> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => Err(OutputError::NotRegular(path.to_path_buf(), kind(&m.file_type()))),
        Ok(_) if !force => Err(OutputError::Exists(path.to_path_buf())),
        _ => Ok(()),
    }
}

/// What a file that is not a regular file is, for the message.
fn kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_block_device() || t.is_char_device() {
            return "a device";
        }
        if t.is_fifo() {
            return "a named pipe";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_symlink() {
        "a symbolic link"
    } else if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// The default output of a command on a scene: the scene file's stem (or `embedded_stem` for an
/// embedded scene) with `extension`, in the current directory.
pub fn default_name(scene: Option<&Path>, embedded_stem: &str, extension: &str) -> PathBuf {
    let mut name = scene.and_then(|p| p.file_stem()).map(|s| s.to_os_string()).unwrap_or_else(|| embedded_stem.into());
    name.push(".");
    name.push(extension);
    PathBuf::from(name)
}

/// The temporary file for `path` in the same directory (so that a rename puts it in place):
/// `.<name>.<purpose>-<process id>`.
pub fn temporary_path(path: &Path, purpose: &str) -> Result<PathBuf, OutputError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path.file_name().ok_or_else(|| OutputError::NotAFileName(path.to_path_buf()))?;
    let mut name = std::ffi::OsString::from(".");
    name.push(file_name);
    name.push(format!(".{purpose}-{}", std::process::id()));
    Ok(dir.join(name))
}

/// The file name that a temporary of [`temporary_path`] named `name` stands for (`b.mcap` for
/// `.b.mcap.resume-42`), or `None` for any other name: how a later process tells what a killed
/// one left behind.
pub fn temporary_target(name: &str) -> Option<&str> {
    let (file, suffix) = name.strip_prefix('.')?.rsplit_once('.')?;
    let (purpose, pid) = suffix.split_once('-')?;
    let letters = !purpose.is_empty() && purpose.bytes().all(|b| b.is_ascii_lowercase());
    let digits = !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit());
    (letters && digits).then_some(file)
}

/// Write `bytes` to `path` through a temporary file put in place with [`place`], holding the
/// output's lock meanwhile.
pub fn write_new(path: &Path, bytes: &[u8], force: bool) -> Result<(), OutputError> {
    let _lock = OutputLock::acquire(path)?;
    refuse_existing(path, force)?;
    let tmp = Temporary::new(path, "tmp")?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp.path())
        .map_err(|e| OutputError::CreateTemporary(tmp.path().to_path_buf(), e))?;
    f.write_all(bytes).and_then(|()| f.sync_all()).map_err(|e| OutputError::Write(tmp.path().to_path_buf(), e))?;
    drop(f);
    tmp.place(path, force)
}

/// A temporary file beside an output ([`temporary_path`]), removed when dropped: an error or a
/// panic on the way leaves nothing behind, and once put in place only the output's name remains.
#[derive(Debug)]
pub struct Temporary {
    path: PathBuf,
}

impl Temporary {
    /// The name only: the caller (or a library it hands the name to) creates the file.
    pub fn new(output: &Path, purpose: &str) -> Result<Temporary, OutputError> {
        Ok(Temporary { path: temporary_path(output, purpose)? })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Put the finished file at `path`: without `force` an existing `path` is an error (checked
    /// atomically where the file system has hard links); nothing but a regular file is replaced.
    pub fn place(self, path: &Path, force: bool) -> Result<(), OutputError> {
        if force {
            return replace(&self.path, path);
        }
        // No clobbering: a hard link fails if `path` exists (also if it appeared meanwhile).
        match std::fs::hard_link(&self.path, path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(OutputError::Exists(path.to_path_buf())),
            Err(_) if std::fs::symlink_metadata(path).is_ok() => Err(OutputError::Exists(path.to_path_buf())),
            // No hard links on this file system: fall back to a rename.
            Err(_) => std::fs::rename(&self.path, path).map_err(|e| OutputError::Rename(self.path.clone(), e)),
        }
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        // After a rename there is nothing left to remove; after a hard link, the extra name.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// An exclusive hold on an output's name for the life of its writer: the advisory lock of
/// `.<name>.lock` beside it, so that a second `run`, `relax`, `resume` or export to the same name
/// is refused rather than both writing one file. The lock file goes when the hold ends (it is
/// removed before it is unlocked; a process that opened it meanwhile sees that it is no longer
/// the file at that name and tries again).
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    _file: std::fs::File,
}

/// Attempts at taking a lock whose file a finishing holder removes meanwhile.
const LOCK_ATTEMPTS: usize = 8;

/// The lock file of `output`: `.<name>.lock` beside it.
pub fn lock_path(output: &Path) -> Result<PathBuf, OutputError> {
    let mut name = std::ffi::OsString::from(".");
    name.push(output.file_name().ok_or_else(|| OutputError::NotAFileName(output.to_path_buf()))?);
    name.push(".lock");
    Ok(output.with_file_name(name))
}

impl OutputLock {
    pub fn acquire(output: &Path) -> Result<OutputLock, OutputError> {
        let path = lock_path(output)?;
        let lock_error = |e| OutputError::Lock(path.clone(), e);
        for _ in 0..LOCK_ATTEMPTS {
            let file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(lock_error)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(OutputError::Busy(output.to_path_buf(), path));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(lock_error(e)),
            }
            if same_file(&file, &path) {
                return Ok(OutputLock { path, _file: file });
            }
        }
        Err(OutputError::Busy(output.to_path_buf(), path))
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Removed while still locked; the file closes (and unlocks) after this.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether the open `file` is the one now at `path`.
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

/// Put the finished temporary file `tmp` in place of `path`.
pub fn replace(tmp: &Path, path: &Path) -> Result<(), OutputError> {
    refuse_existing(path, true)?;
    std::fs::rename(tmp, path).map_err(|e| OutputError::Replace(tmp.to_path_buf(), path.to_path_buf(), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_scene_and_stay_beside_the_file() {
        assert_eq!(
            default_name(Some(Path::new("scenes/small-flow.toml")), "circle", "mcap"),
            Path::new("small-flow.mcap")
        );
        assert_eq!(default_name(None, "default", "fe"), Path::new("default.fe"));
        let pid = std::process::id();
        assert_eq!(
            temporary_path(Path::new("a/b.mcap"), "resume").unwrap(),
            Path::new(&format!("a/.b.mcap.resume-{pid}"))
        );
        assert_eq!(temporary_path(Path::new("b.fe"), "tmp").unwrap(), Path::new(&format!("./.b.fe.tmp-{pid}")));
        assert_eq!(temporary_target(&format!(".b.mcap.resume-{pid}")), Some("b.mcap"));
        for other in
            [".b.mcap.lock", ".b.mcap.part-", ".b.mcap.-12", ".b.mcap.part-12x", ".b.mcap.Part-12", "b.mcap.part-1"]
        {
            assert_eq!(temporary_target(other), None, "{other}");
        }
    }

    #[test]
    fn an_existing_file_is_kept_without_force() {
        let dir = std::env::temp_dir().join(format!("foamflow-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.txt");
        write_new(&path, b"one", false).unwrap();
        let e = write_new(&path, b"two", false).unwrap_err();
        assert_eq!(e.to_string(), format!("`{}` exists; use --force to overwrite it", path.display()));
        assert!(refuse_existing(&path, false).is_err() && refuse_existing(&path, true).is_ok());
        assert_eq!(std::fs::read(&path).unwrap(), b"one");
        write_new(&path, b"two", true).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_temporary_file_never_outlives_its_writer() {
        let dir = std::env::temp_dir().join(format!("foamfiles-temporary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.rrd");
        // Dropped unplaced (a failed writer): gone.
        let tmp = Temporary::new(&path, "tmp").unwrap();
        std::fs::write(tmp.path(), b"half").unwrap();
        drop(tmp);
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        // Placed: only the output is left; placed again without force: refused, output kept.
        for (bytes, force) in [(&b"one"[..], false), (b"two", false), (b"three", true)] {
            let tmp = Temporary::new(&path, "tmp").unwrap();
            std::fs::write(tmp.path(), bytes).unwrap();
            let placed = tmp.place(&path, force);
            assert_eq!(placed.is_ok(), bytes != b"two", "{placed:?}");
        }
        assert_eq!(std::fs::read(&path).unwrap(), b"three");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no temporary file is left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
