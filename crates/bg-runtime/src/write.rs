//! Writing a file without destroying what is there: the destination
//! resolved through symlinks, a temporary file beside it renamed over it,
//! special files written directly, temporary files removed on any exit.
//!
//! What [`write_atomic`] (and [`Staged`], which the plots draw into) does
//! with the path it is given:
//!
//! - a symlink (a chain of them, dangling or not) is followed: its final
//!   target is written and the link kept;
//! - a regular file (or a new one) is replaced atomically: a temporary file
//!   in the target's folder, fsync'ed, renamed over it, with the mode (and,
//!   where allowed, the owner) of the file it replaces;
//! - a regular file with other hard links is rewritten in place once the
//!   whole text is ready (a rename would split it from its other names);
//! - a character device, FIFO or socket (`/dev/null`, `/dev/stdout`, a
//!   pipe) is opened and written directly, never replaced;
//! - a folder is an error.
//!
//! Temporary names fit the usual limit of a file name (255 bytes) whatever
//! the destination's name, and every temporary file still on disk is listed
//! so that a signal handler can remove them ([`remove_temp_files`]) before
//! the process exits.

use std::fs::{self, File, Metadata};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The longest file name most file systems take, in bytes.
pub const NAME_MAX: usize = 255;

/// Symlinks followed at most from an output path to its target (as Linux).
const MAX_LINKS: usize = 40;

/// The temporary files not yet renamed or removed.
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Remove every temporary file a writer of this process has not finished:
/// for a signal handler, before it exits.
pub fn remove_temp_files() {
    let pending = match PENDING.lock() {
        Ok(p) => p,
        Err(poisoned) => poisoned.into_inner(),
    };
    for p in pending.iter() {
        let _ = fs::remove_file(p);
    }
}

fn register(p: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        v.push(p.to_path_buf());
    }
}

fn unregister(p: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        v.retain(|q| q != p);
    }
}

/// How the bytes reach the destination.
#[derive(Debug)]
enum How {
    /// A temporary file renamed over the path (which may not exist yet);
    /// the metadata of the file replaced, to keep its mode and owner.
    Replace(Option<Metadata>),
    /// Rewritten in place: a regular file with other hard links.
    InPlace,
    /// Opened and written: a device, FIFO or socket.
    Direct,
}

/// Follow `path` through symlinks to what is to be written: the final
/// target (which may not exist) and how to write it.
fn resolve(path: &Path) -> io::Result<(PathBuf, How)> {
    match fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("`{}` is a folder", path.display()),
        )),
        // opened by its own path: the kernel follows links such as
        // /dev/stdout → /proc/self/fd/1 → a pipe
        Ok(m) if !m.is_file() => Ok((path.to_path_buf(), How::Direct)),
        Ok(m) => {
            let real = fs::canonicalize(path)?;
            Ok(if links(&m) > 1 {
                (real, How::InPlace)
            } else {
                (real, How::Replace(Some(m)))
            })
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => dangling(path),
        Err(e) => match fs::symlink_metadata(path) {
            Ok(l) if l.file_type().is_symlink() => dangling(path),
            _ => Err(e),
        },
    }
}

/// The file a chain of symlinks ends at that does not exist yet (or the
/// path itself): it is created there.
fn dangling(path: &Path) -> io::Result<(PathBuf, How)> {
    let mut p = path.to_path_buf();
    for _ in 0..=MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            Ok(_) => return resolve(&p),
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok((p, How::Replace(None))),
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::new(
        io::ErrorKind::InvalidInput,
        format!(
            "`{}`: more than {MAX_LINKS} symbolic links (a loop?)",
            path.display()
        ),
    ))
}

#[cfg(unix)]
fn links(m: &Metadata) -> u64 {
    std::os::unix::fs::MetadataExt::nlink(m)
}

#[cfg(not(unix))]
fn links(_: &Metadata) -> u64 {
    1
}

/// A temporary file's name for the destination `name`: `.NAME.tmp-PID-N`
/// (then `.EXT`), with NAME cut (at a character) so that the whole fits
/// [`NAME_MAX`] bytes.
pub fn temp_name(name: &str, pid: u32, n: usize, ext: &str) -> String {
    let mut tail = format!(".tmp-{pid}-{n}");
    if !ext.is_empty() {
        tail.push('.');
        tail.push_str(ext);
    }
    let room = NAME_MAX.saturating_sub(1 + tail.len());
    let mut cut = name.len().min(room);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    format!(".{}{tail}", &name[..cut])
}

/// A file being written: the bytes go to [`Staged::path`] (a temporary
/// file, or the destination itself when it is written directly), and
/// [`Staged::commit`] puts them in place. Dropped uncommitted, the
/// temporary file is removed.
pub struct Staged {
    dest: PathBuf,
    tmp: PathBuf,
    how: How,
    done: bool,
}

impl Staged {
    /// Prepare to write `path`; `ext` (no dot, may be empty) ends the
    /// temporary name, for writers that choose their format by extension.
    pub fn new(path: &Path, ext: &str) -> io::Result<Staged> {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let (dest, how) = resolve(path)?;
        let tmp = match how {
            How::Replace(_) => {
                let name = dest.file_name().ok_or_else(|| {
                    io::Error::new(
                        io::ErrorKind::InvalidInput,
                        format!("`{}` has no file name", path.display()),
                    )
                })?;
                let n = COUNTER.fetch_add(1, Ordering::Relaxed);
                let tmp_name = temp_name(&name.to_string_lossy(), std::process::id(), n, ext);
                let tmp = dest.with_file_name(tmp_name);
                register(&tmp);
                tmp
            }
            // the text is made in memory, or drawn into a temporary file
            // of the system's folder, then copied
            How::InPlace | How::Direct => {
                let n = COUNTER.fetch_add(1, Ordering::Relaxed);
                let tmp = std::env::temp_dir().join(temp_name("bgc", std::process::id(), n, ext));
                register(&tmp);
                tmp
            }
        };
        Ok(Staged {
            dest,
            tmp,
            how,
            done: false,
        })
    }

    /// Where the writer puts the bytes.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Put the bytes written to [`Staged::path`] in place.
    pub fn commit(mut self) -> io::Result<()> {
        let res = match &self.how {
            How::Replace(old) => {
                let f = File::options().write(true).open(&self.tmp)?;
                if let Some(old) = old {
                    keep_owner_and_mode(&f, old);
                }
                f.sync_all()?;
                drop(f);
                fs::rename(&self.tmp, &self.dest).map(|()| sync_dir(&self.dest))
            }
            How::InPlace | How::Direct => {
                let bytes = fs::read(&self.tmp)?;
                write_into(&self.dest, &bytes, matches!(self.how, How::InPlace))
            }
        };
        self.done = res.is_ok() && matches!(self.how, How::Replace(_));
        res
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(&self.tmp);
        }
        unregister(&self.tmp);
    }
}

/// Open an existing file and write `bytes` into it (truncating a regular
/// one): in place, keeping its links, mode and owner.
fn write_into(dest: &Path, bytes: &[u8], regular: bool) -> io::Result<()> {
    let mut f = File::options().write(true).truncate(regular).open(dest)?;
    f.write_all(bytes)?;
    if regular {
        f.sync_all()?;
    }
    Ok(())
}

#[cfg(unix)]
fn keep_owner_and_mode(f: &File, old: &Metadata) {
    use std::os::unix::fs::MetadataExt;
    // the owner first: changing it may clear set-id bits of the mode
    let _ = std::os::unix::fs::fchown(f, Some(old.uid()), Some(old.gid()));
    let _ = f.set_permissions(old.permissions());
}

#[cfg(not(unix))]
fn keep_owner_and_mode(f: &File, old: &Metadata) {
    let _ = f.set_permissions(old.permissions());
}

/// Write `bytes` to `path` without destroying what is there (see the
/// module's documentation): atomically for a regular file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let (dest, how) = resolve(path)?;
    match how {
        How::InPlace => return write_into(&dest, bytes, true),
        How::Direct => return write_into(&dest, bytes, false),
        How::Replace(_) => {}
    }
    let staged = Staged::new(path, "")?;
    {
        let mut f = File::create(staged.path())?;
        f.write_all(bytes)?;
    }
    staged.commit()
}

/// Best-effort fsync of the folder `path` is in (after a rename).
pub(crate) fn sync_dir(path: &Path) {
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_fit_the_limit() {
        let long = "x".repeat(300);
        for name in ["a.csv", long.as_str(), &format!("{}é.csv", "y".repeat(250))] {
            for ext in ["", "png"] {
                let t = temp_name(name, u32::MAX, usize::MAX, ext);
                assert!(t.len() <= NAME_MAX, "{} bytes: {t}", t.len());
                assert!(t.starts_with('.') && t.contains(".tmp-"));
                assert!(ext.is_empty() || t.ends_with(".png"));
            }
        }
        assert_eq!(temp_name("a.csv", 7, 3, ""), ".a.csv.tmp-7-3");
    }
}
