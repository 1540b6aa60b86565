//! Where a pipeline's files live, who owns a pipeline's name, and removing what it leaves.
//!
//! - **Runtime directory** ([`runtime_dir`]): `$ENGRAM_RUNTIME_DIR`, else `/tmp/engram-<uid>`,
//!   created `0700` and refused unless it is a real directory owned by this user. iceoryx2's root
//!   directory (its node and service records and event sockets) is this directory, so the files
//!   of one user are out of reach of every other, and a directory another user (root) created
//!   first cannot lock anyone out. Pipeline locks and launcher scratch folders live here too.
//! - **File prefix** ([`crate::file_prefix`]): `engram_<pipeline>_U<uid>_`. Shared memory in
//!   `/dev/shm` has one namespace for all users; the uid keeps two users' pipelines of the same
//!   name apart, and the upper-case `U` (never in a pipeline name) keeps pipeline `a`'s prefix
//!   from matching pipeline `a_b`'s files.
//! - **Pipeline lock** ([`PipelineLock`]): `flock` on `<runtime>/<pipeline>.lock`, held by the
//!   process that owns the name (the launcher) for its whole life and released by the kernel
//!   when it dies, however it dies. The file holds the owner's pid, for the error message.
//! - **Users** ([`join`]): every process with a [`crate::Bus`] of the pipeline holds a *shared*
//!   `flock` on `<runtime>/<pipeline>.users` for as long as the bus exists.
//! - **Sweep** ([`sweep`]): removes a pipeline's files only when nothing of it runs: nobody holds
//!   its lock, nobody holds a shared lock on its users file (the sweep takes it exclusively, so a
//!   process that starts meanwhile waits for the sweep instead of losing its fresh files), and no
//!   iceoryx2 node of it is alive. Every engram process calls it at exit, so the last one out
//!   leaves nothing behind, also when its launcher was killed.
//! - **Hardening** ([`harden`]): iceoryx2 creates one per-prefix management segment
//!   (`…node.<version>.global_mgmt`) world-writable by design (it calls `fchmod(0666)` after
//!   creating it, so no umask helps); engram checks that it is its own and sets it to `0600`.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use iceoryx2::prelude::*;

use crate::error::BusError;
use crate::Ipc;

/// The environment variable that moves the runtime directory.
pub const RUNTIME_DIR_ENV: &str = "ENGRAM_RUNTIME_DIR";

/// Where iceoryx2 puts shared-memory segments (one namespace for every user of the host).
pub const SHM_DIR: &str = "/dev/shm";

/// Longest path of a Unix socket (`sun_path` holds 108 bytes with the terminating NUL).
const MAX_SOCKET_PATH: usize = 107;
/// Longest name iceoryx2 gives an event socket after the prefix: a u128 port id (39 digits at
/// most) and `.event`.
const EVENT_SOCKET_TAIL: usize = 39 + ".event".len();

/// The effective user id of this process.
pub fn uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The runtime directory: `$ENGRAM_RUNTIME_DIR` if set, else `/tmp/engram-<uid>`.
pub fn runtime_dir() -> PathBuf {
    match std::env::var_os(RUNTIME_DIR_ENV) {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => PathBuf::from(format!("/tmp/engram-{}", uid())),
    }
}

fn runtime_err(path: &Path, reason: impl Into<String>) -> BusError {
    BusError::RuntimeDir {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// Creates the runtime directory (mode `0700`) if it is missing and checks it: an absolute path,
/// a directory and not a symlink, owned by this user; group and other access is removed.
pub fn ensure_runtime_dir() -> Result<PathBuf, BusError> {
    let dir = runtime_dir();
    if !dir.is_absolute() {
        return Err(runtime_err(
            &dir,
            format!("{RUNTIME_DIR_ENV} must be an absolute path"),
        ));
    }
    if std::fs::symlink_metadata(&dir).is_err() {
        match std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(&dir)
        {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(runtime_err(&dir, format!("cannot create it: {e}"))),
        }
    }
    let md = std::fs::symlink_metadata(&dir)
        .map_err(|e| runtime_err(&dir, format!("cannot read it: {e}")))?;
    if !md.file_type().is_dir() {
        return Err(runtime_err(
            &dir,
            "is not a directory (a symlink or a file): remove it or set ENGRAM_RUNTIME_DIR",
        ));
    }
    if md.uid() != uid() {
        return Err(runtime_err(
            &dir,
            format!(
                "is owned by uid {}, not by you (uid {}): another user made it; remove it or set \
                 {RUNTIME_DIR_ENV}",
                md.uid(),
                uid()
            ),
        ));
    }
    if md.mode() & 0o077 != 0 {
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| runtime_err(&dir, format!("cannot make it private (0700): {e}")))?;
    }
    Ok(dir)
}

/// Checks that iceoryx2's event sockets of `prefix` fit a Unix socket path under `root`.
pub(crate) fn check_socket_room(root: &Path, prefix: &str) -> Result<(), BusError> {
    let longest = root.as_os_str().len() + 1 + prefix.len() + EVENT_SOCKET_TAIL;
    if longest > MAX_SOCKET_PATH {
        return Err(runtime_err(
            root,
            format!(
                "too long for iceoryx2's event sockets ({longest} > {MAX_SOCKET_PATH} bytes with \
                 prefix {prefix}): use a shorter {RUNTIME_DIR_ENV} or pipeline name"
            ),
        ));
    }
    Ok(())
}

/// The directories that can hold files of a pipeline: `/dev/shm` and iceoryx2's directories
/// under the runtime directory.
pub fn pipeline_dirs() -> Vec<PathBuf> {
    let root = runtime_dir();
    vec![
        PathBuf::from(SHM_DIR),
        root.join("nodes"),
        root.join("services"),
        root.clone(),
    ]
}

/// The files of `pipeline` present now (shared memory and iceoryx2's records).
pub fn pipeline_files(pipeline: &str) -> Vec<PathBuf> {
    let prefix = crate::file_prefix(pipeline);
    let mut found = Vec::new();
    for dir in pipeline_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(e.path());
            }
        }
    }
    found
}

/// The lock file of `pipeline`.
pub fn lock_path(pipeline: &str) -> PathBuf {
    runtime_dir().join(format!("{pipeline}.lock"))
}

/// The users file of `pipeline` (see [`join`]).
pub fn users_path(pipeline: &str) -> PathBuf {
    runtime_dir().join(format!("{pipeline}.users"))
}

fn open_lock_file(path: &Path) -> Result<File, BusError> {
    std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| BusError::Lock {
            path: path.display().to_string(),
            reason: format!("cannot open it: {e}"),
        })
}

/// `flock(op)`, retried when a signal interrupts it; `Ok(false)` when a non-blocking lock is
/// held by someone else.
fn flock(file: &File, path: &Path, op: libc::c_int) -> Result<bool, BusError> {
    loop {
        // SAFETY: flock on a descriptor the caller owns.
        let rc = unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(file), op) };
        if rc == 0 {
            return Ok(true);
        }
        let e = std::io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EINTR) => continue,
            Some(libc::EWOULDBLOCK) if op & libc::LOCK_NB != 0 => return Ok(false),
            _ => {
                return Err(BusError::Lock {
                    path: path.display().to_string(),
                    reason: format!("cannot lock it: {e}"),
                })
            }
        }
    }
}

/// Opens `path` and locks it with `op`, making sure the lock is on the file the path names
/// *now*: lock files are removed by whoever releases them last ([`PipelineLock`]'s drop, a
/// [`sweep`]), so a file opened just before its removal is let go and the path opened again.
/// `Ok(Err(file))`: a non-blocking lock is held by someone else (the file, to read its pid).
fn locked(path: &Path, op: libc::c_int) -> Result<Result<File, File>, BusError> {
    use std::os::unix::fs::MetadataExt as _;
    loop {
        let file = open_lock_file(path)?;
        if !flock(&file, path, op)? {
            return Ok(Err(file));
        }
        let ours = file.metadata().map(|m| (m.dev(), m.ino())).ok();
        let named = std::fs::symlink_metadata(path)
            .map(|m| (m.dev(), m.ino()))
            .ok();
        if ours.is_some() && ours == named {
            return Ok(Ok(file));
        }
    }
}

/// A process's membership of a pipeline: a shared `flock` on its users file, held until dropped.
/// Waits while a [`sweep`] of the pipeline runs.
#[derive(Debug)]
pub struct Membership {
    _file: File,
}

/// Joins `pipeline` (see [`Membership`]); [`crate::Bus`] does this before it creates its node.
pub fn join(pipeline: &str) -> Result<Membership, BusError> {
    ensure_runtime_dir()?;
    let path = users_path(pipeline);
    let file = match locked(&path, libc::LOCK_SH)? {
        Ok(f) | Err(f) => f, // a blocking lock always succeeds
    };
    Ok(Membership { _file: file })
}

/// Exclusive ownership of a pipeline name on this host (for this user): an `flock` on
/// `<runtime>/<pipeline>.lock`, released when dropped or when the process dies.
#[derive(Debug)]
pub struct PipelineLock {
    _file: File,
    path: PathBuf,
    pipeline: String,
}

impl PipelineLock {
    /// Takes the lock of `pipeline`, or fails with [`BusError::PipelineLive`] naming the pid of
    /// the process that holds it.
    pub fn acquire(pipeline: &str) -> Result<PipelineLock, BusError> {
        match Self::try_acquire(pipeline)? {
            Ok(lock) => Ok(lock),
            Err(pid) => Err(BusError::PipelineLive {
                pipeline: pipeline.to_string(),
                holder: describe_pid(pid),
                lock: lock_path(pipeline).display().to_string(),
            }),
        }
    }

    /// Takes the lock of `pipeline` if it is free: `Ok(Ok(lock))`, or `Ok(Err(pid))` with the
    /// holder's pid (`None` if it has not written it yet).
    pub fn try_acquire(pipeline: &str) -> Result<Result<PipelineLock, Option<u32>>, BusError> {
        crate::validate_pipeline_name(pipeline)?;
        ensure_runtime_dir()?;
        let path = lock_path(pipeline);
        let io = |what: &str, e: std::io::Error| BusError::Lock {
            path: path.display().to_string(),
            reason: format!("{what}: {e}"),
        };
        let mut file = match locked(&path, libc::LOCK_EX | libc::LOCK_NB)? {
            Ok(f) => f,
            Err(mut file) => {
                // The holder writes its pid right after it took the lock: give it a moment.
                for _ in 0..50 {
                    let mut text = String::new();
                    let _ = file.rewind();
                    let _ = file.read_to_string(&mut text);
                    if let Ok(pid) = text.trim().parse::<u32>() {
                        return Ok(Err(Some(pid)));
                    }
                    std::thread::sleep(std::time::Duration::from_millis(2));
                }
                return Ok(Err(None));
            }
        };
        file.set_len(0).map_err(|e| io("cannot write it", e))?;
        file.rewind().map_err(|e| io("cannot write it", e))?;
        write!(file, "{}", std::process::id()).map_err(|e| io("cannot write it", e))?;
        file.flush().map_err(|e| io("cannot write it", e))?;
        Ok(Ok(PipelineLock {
            _file: file,
            path,
            pipeline: pipeline.to_string(),
        }))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The pipeline it locks.
    pub fn pipeline(&self) -> &str {
        &self.pipeline
    }
}

impl Drop for PipelineLock {
    fn drop(&mut self) {
        // Removed while still held: whoever opened it meanwhile finds it gone once it gets the
        // lock, and opens the path again (`locked`). The runtime directory keeps no lock files of
        // pipelines that do not run.
        let _ = std::fs::remove_file(&self.path);
    }
}

fn describe_pid(pid: Option<u32>) -> String {
    match pid {
        Some(p) => format!("pid {p}"),
        None => "a process that has not written its pid yet".into(),
    }
}

/// A live iceoryx2 node of a pipeline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveNode {
    /// Node name (`sim`, `recorder`, `echo`, …).
    pub name: String,
    /// Its process.
    pub pid: u32,
}

impl std::fmt::Display for LiveNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (pid {})", self.name, self.pid)
    }
}

/// The live nodes of `pipeline`. Dead nodes' leftovers (a process killed with SIGKILL) are
/// removed on the way, as iceoryx2 does when a node is created.
pub fn live_nodes(pipeline: &str) -> Result<Vec<LiveNode>, BusError> {
    let config = crate::iceoryx2_config(pipeline)?;
    if !runtime_dir().join("nodes").exists() {
        // No node was ever made under this runtime directory.
        return Ok(Vec::new());
    }
    let mut live = Vec::new();
    let mut dead = Vec::new();
    let listed = Node::<Ipc>::list(&config, |state| {
        match state {
            NodeState::Alive(view) => live.push(node_of(view.id(), view.details())),
            NodeState::Dead(view) => dead.push(view),
            // Another user's node, or one that is half made: treat it as running.
            NodeState::Inaccessible(id) | NodeState::Undefined(id) => live.push(LiveNode {
                name: "?".into(),
                pid: id.pid::<Ipc>().map(|p| p.value() as u32).unwrap_or(0),
            }),
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        return Err(BusError::Open {
            topic: format!("engram/{pipeline}/*"),
            what: "node list",
            source: e.into(),
        });
    }
    for view in dead {
        let _ = view.try_remove_stale_resources();
    }
    Ok(live)
}

fn node_of(
    id: &iceoryx2::identifiers::UniqueNodeId,
    details: &Option<iceoryx2::node::NodeDetails>,
) -> LiveNode {
    LiveNode {
        name: details
            .as_ref()
            .map(|d| d.name().to_string())
            .unwrap_or_else(|| "?".into()),
        pid: id.pid::<Ipc>().map(|p| p.value() as u32).unwrap_or(0),
    }
}

use iceoryx2::node::NodeView as _;

/// What [`sweep`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sweep {
    /// Nothing of the pipeline runs; this many files were removed.
    Removed(usize),
    /// Another process holds the pipeline's lock (its launcher): it cleans up at its end.
    Locked(Option<u32>),
    /// These nodes of the pipeline still run (empty: a process has its bus open but no node
    /// yet, it is joining).
    InUse(Vec<LiveNode>),
}

/// Removes every file of `pipeline` (and its users file) if nothing of it runs: no process has
/// its bus open (holds its users file), nobody else holds its lock (`held`: the caller's own
/// lock, if it has one) and no iceoryx2 node of it is alive. Call it after this process's own
/// [`crate::Bus`] of the pipeline is dropped.
pub fn sweep(pipeline: &str, held: Option<&PipelineLock>) -> Result<Sweep, BusError> {
    // First: no process may have the bus open (each holds the users file shared while it does).
    // Held exclusively until the files are gone, so a process joining now waits for us. Taken
    // before the name lock: of several processes leaving at once, the last one to let go of its
    // bus always gets it (and, if no launcher owns the name, sweeps).
    let users = users_path(pipeline);
    let mut users_lock = locked(&users, libc::LOCK_EX | libc::LOCK_NB)?;
    if held.is_some() {
        // The caller owns the name: whoever holds the users file is a real user, or one that is
        // just leaving. Give those a moment.
        let until = std::time::Instant::now() + std::time::Duration::from_millis(500);
        while users_lock.is_err() && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(10));
            users_lock = locked(&users, libc::LOCK_EX | libc::LOCK_NB)?;
        }
    }
    let Ok(_users_file) = users_lock else {
        return Ok(Sweep::InUse(live_nodes(pipeline)?));
    };
    let _own;
    if held.is_none() {
        match PipelineLock::try_acquire(pipeline)? {
            Ok(lock) => _own = lock,
            Err(pid) => return Ok(Sweep::Locked(pid)),
        }
    }
    let live = live_nodes(pipeline)?;
    if !live.is_empty() {
        return Ok(Sweep::InUse(live));
    }
    let mut removed = 0;
    for path in pipeline_files(pipeline) {
        let ok = if path.is_dir() {
            std::fs::remove_dir_all(&path).is_ok()
        } else {
            std::fs::remove_file(&path).is_ok()
        };
        removed += ok as usize;
    }
    // Nobody uses the pipeline and we hold its users file: remove it too (a process joining
    // meanwhile waits for our lock, then finds the file gone and makes a new one).
    let _ = std::fs::remove_file(&users);
    Ok(Sweep::Removed(removed))
}

/// [`sweep`] for a process that leaves: ignores every error (there is nothing left to do about
/// them at exit).
pub fn sweep_at_exit(pipeline: &str) {
    let _ = sweep(pipeline, None);
}

/// Makes `pipeline`'s shared-memory files private: each must belong to this user (else
/// [`BusError::ForeignFile`]: someone else made a file with our name to read or steer the bus),
/// and loses any group or other access (iceoryx2 makes the management segment `0666`). Called
/// by [`crate::Bus`] after it created its iceoryx2 node.
pub fn harden(pipeline: &str) -> Result<(), BusError> {
    let prefix = crate::file_prefix(pipeline);
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return Ok(());
    };
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let path = e.path();
        // O_NOFOLLOW: a symlink planted under our name is refused, not followed.
        let file = match std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .open(&path)
        {
            Ok(f) => f,
            // Removed meanwhile, or not readable by us (0200 while iceoryx2 initialises it, or
            // someone else's): checked by owner below when it can be opened.
            Err(_) => match std::fs::symlink_metadata(&path) {
                Ok(md) if md.uid() != uid() => {
                    return Err(BusError::ForeignFile {
                        path: path.display().to_string(),
                        owner: md.uid(),
                    })
                }
                _ => continue,
            },
        };
        let Ok(md) = file.metadata() else { continue };
        if md.uid() != uid() {
            return Err(BusError::ForeignFile {
                path: path.display().to_string(),
                owner: md.uid(),
            });
        }
        if md.mode() & 0o077 != 0 {
            file.set_permissions(std::fs::Permissions::from_mode(md.mode() & 0o700))
                .map_err(|e| BusError::Lock {
                    path: path.display().to_string(),
                    reason: format!("cannot make it private: {e}"),
                })?;
        }
    }
    Ok(())
}

/// Whether process `pid` exists.
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for the process; nothing is sent.
    let rc = unsafe { libc::kill(pid as libc::pid_t, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_prefix_of_one_pipeline_never_matches_another_pipelines_files() {
        let a = crate::file_prefix("a");
        for other in ["a_b", "a-b", "ab", "a_u0"] {
            assert!(
                !crate::file_prefix(other).starts_with(&a),
                "{a} matches {other}"
            );
        }
    }

    #[test]
    fn a_second_lock_of_a_name_is_refused_naming_the_holder() {
        let name = format!("t{}-lock", std::process::id());
        let first = PipelineLock::acquire(&name).unwrap();
        // flock locks belong to the open file: a second open in the same process conflicts too.
        match PipelineLock::acquire(&name) {
            Err(BusError::PipelineLive { holder, .. }) => {
                assert_eq!(holder, format!("pid {}", std::process::id()))
            }
            other => panic!("{other:?}"),
        }
        drop(first);
        assert!(
            !lock_path(&name).exists(),
            "the last holder removes the lock file"
        );
        let again = PipelineLock::acquire(&name).expect("free again once dropped");
        assert!(lock_path(&name).exists());
        drop(again);
    }

    #[test]
    fn the_lock_stays_exclusive_while_holders_remove_its_file() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        use std::sync::Arc;
        let name = format!("t{}-race", std::process::id());
        let holders = Arc::new(AtomicUsize::new(0));
        let taken = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..4)
            .map(|_| {
                let (name, holders, taken) = (name.clone(), holders.clone(), taken.clone());
                std::thread::spawn(move || {
                    for _ in 0..200 {
                        if let Ok(Ok(lock)) = PipelineLock::try_acquire(&name) {
                            assert_eq!(holders.fetch_add(1, Ordering::SeqCst), 0, "two holders");
                            taken.fetch_add(1, Ordering::SeqCst);
                            std::thread::yield_now();
                            holders.fetch_sub(1, Ordering::SeqCst);
                            drop(lock);
                        }
                    }
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert!(taken.load(Ordering::SeqCst) > 0);
        assert!(!lock_path(&name).exists());
    }

    #[test]
    fn a_too_long_runtime_directory_is_refused_before_iceoryx2_fails() {
        let long = PathBuf::from(format!("/tmp/{}", "x".repeat(60)));
        let e = check_socket_room(&long, &crate::file_prefix(&"p".repeat(32))).unwrap_err();
        assert!(e.to_string().contains("too long"), "{e}");
        check_socket_room(Path::new("/tmp/engram-1000"), &crate::file_prefix("tmaze")).unwrap();
    }
}
