//! One lock file per shard (`shards/shard-IIII-of-NNNN.lock`), so that two runs never compute
//! one shard into one results directory at once, and so that `ipva status` can tell a shard
//! that is running from one whose run died.
//!
//! The file is created exclusively (`O_CREAT | O_EXCL`) and holds who runs the shard: the
//! process id, the host and the start time. It is removed when the run ends, however it ends
//! short of SIGKILL; a lock left behind is *stale* when its host is this one and its process
//! is gone (or is no longer ipva), and the next run removes it with a warning. A lock from
//! another host cannot be checked from here: it is reported with its host, for the user to
//! judge.

use std::fs::OpenOptions;
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};

/// Who holds a lock, as written in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    pub started: String,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PID {} on {} since {}", self.pid, self.host, self.started)
    }
}

/// Whether the holder of a lock still runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    Alive,
    /// Its process is gone (or is another program now): the lock is stale.
    Dead,
    /// It runs on another host, which cannot be checked from here.
    OtherHost,
}

/// Why a lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{} is held by {holder}{}", .file.display(), match .liveness {
        Liveness::OtherHost => " (another host: if no ipva runs there any more, remove the file)",
        _ => "",
    })]
    Held { file: PathBuf, holder: Holder, liveness: Liveness },
    #[error("{what} the lock {}: {source}", path.display())]
    Io { what: &'static str, path: PathBuf, source: std::io::Error },
}

/// A held lock; dropping it removes the file.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// This host's name (`unknown` if it cannot be read).
pub fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// Whether process `pid` on this host is alive and still an ipva.
fn process_alive(pid: u32) -> bool {
    let Ok(id) = libc::pid_t::try_from(pid) else {
        return false;
    };
    if id <= 0 {
        return false;
    }
    // SAFETY: signal 0 only checks that the process exists and may be signalled.
    let rc = unsafe { libc::kill(id, 0) };
    let exists = rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
    if !exists {
        return false;
    }
    // A recycled PID: the process that holds it now is not ipva.
    match std::fs::read(format!("/proc/{pid}/cmdline")) {
        Ok(cmdline) => String::from_utf8_lossy(&cmdline).contains("ipva"),
        Err(_) => true,
    }
}

/// Read a lock file's holder.
pub fn holder(path: &Path) -> Option<Holder> {
    let text = std::fs::read_to_string(path).ok()?;
    let field =
        |key: &str| text.lines().find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('='))).map(str::trim);
    Some(Holder {
        pid: field("pid")?.parse().ok()?,
        host: field("host").unwrap_or("?").to_string(),
        started: field("started").unwrap_or("?").to_string(),
    })
}

/// Whether a lock's holder still runs.
pub fn liveness(holder: &Holder) -> Liveness {
    if holder.host != hostname() {
        Liveness::OtherHost
    } else if process_alive(holder.pid) {
        Liveness::Alive
    } else {
        Liveness::Dead
    }
}

/// The state of a lock file: `None` when there is none (or it cannot be read).
pub fn state(path: &Path) -> Option<(Holder, Liveness)> {
    let h = holder(path)?;
    let l = liveness(&h);
    Some((h, l))
}

/// Take the lock at `path`, removing a stale one (with a warning naming it and its holder).
pub fn acquire(path: &Path, started: &str) -> Result<Lock, LockError> {
    let me = Holder { pid: std::process::id(), host: hostname(), started: started.to_string() };
    for _ in 0..3 {
        match OpenOptions::new().write(true).create_new(true).open(path) {
            Ok(mut file) => {
                let lock = Lock { path: path.to_path_buf() };
                let text = format!("pid={}\nhost={}\nstarted={}\n", me.pid, me.host, me.started);
                file.write_all(text.as_bytes()).and_then(|()| file.sync_all()).map_err(|source| LockError::Io {
                    what: "writing",
                    path: path.to_path_buf(),
                    source,
                })?;
                return Ok(lock);
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {
                let Some(holder) = holder(path) else {
                    // Being written by its creator this instant, or left empty by a crash.
                    if file_age(path).is_some_and(|age| age > 10.0) {
                        eprintln!("[ipva] removing the unreadable stale lock {}", path.display());
                        let _ = std::fs::remove_file(path);
                    } else {
                        std::thread::sleep(std::time::Duration::from_millis(200));
                    }
                    continue;
                };
                match liveness(&holder) {
                    Liveness::Dead => {
                        eprintln!(
                            "[ipva] removing the stale lock {} of {holder}: that process is gone",
                            path.display()
                        );
                        let _ = std::fs::remove_file(path);
                    }
                    liveness => return Err(LockError::Held { file: path.to_path_buf(), holder, liveness }),
                }
            }
            Err(e) => {
                return Err(LockError::Io { what: "creating", path: path.to_path_buf(), source: e });
            }
        }
    }
    Err(LockError::Io {
        what: "taking",
        path: path.to_path_buf(),
        source: std::io::Error::other("it keeps reappearing"),
    })
}

/// Seconds since a file was last modified.
fn file_age(path: &Path) -> Option<f64> {
    let modified = std::fs::metadata(path).ok()?.modified().ok()?;
    Some(modified.elapsed().ok()?.as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lock_is_exclusive_and_a_dead_holder_is_stale() {
        let dir = std::env::temp_dir().join(format!("ipva-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.lock");
        let _ = std::fs::remove_file(&path);
        {
            let _held = acquire(&path, "now").unwrap();
            let h = holder(&path).unwrap();
            assert_eq!((h.pid, h.started.as_str()), (std::process::id(), "now"));
            // This test binary's path contains "ipva".
            assert!(matches!(acquire(&path, "later"), Err(LockError::Held { .. })));
        }
        assert!(!path.exists(), "dropping the lock removes it");
        // A holder whose process is gone (PID beyond pid_max) is stale and replaced.
        std::fs::write(&path, format!("pid=2147483646\nhost={}\nstarted=then\n", hostname())).unwrap();
        assert_eq!(state(&path).map(|s| s.1), Some(Liveness::Dead));
        let lock = acquire(&path, "now").unwrap();
        assert_eq!(holder(&path).unwrap().pid, std::process::id());
        drop(lock);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
