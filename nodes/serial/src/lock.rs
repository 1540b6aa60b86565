//! [`PortLock`]: one pipeline per robot, for the pipeline's whole life.
//!
//! An open serial port is flocked by `serialport`, but that lock goes with the port: while a
//! pipeline reconnects (the cable out, the robot rebooting) the port is closed, and another
//! pipeline could open it and take the robot over. A TCP robot has no such lock at all. So the
//! owner takes an exclusive `flock` on a lock file named after the robot *before* its first
//! open and keeps it until it exits; a second owner is refused naming the port and the holder.
//!
//! **Where**: `/run/lock` (shared by every user, where Linux keeps serial-port locks) when it
//! is a writable directory, else `$XDG_RUNTIME_DIR`, else `/tmp`; the file is
//! `engram-robot-<name>-<crc32 of the key>.lock`, holding `pid <pid> <owner>`.
//!
//! **Keys**: a serial port by the path as given (made absolute) *and* by the device it
//! resolves to when it exists (`/dev/serial/by-id/…` and `/dev/ttyUSB0` are one robot; a
//! pty's link and its `/dev/pts/N` too); a TCP robot by `host:port` as given and by every
//! address it resolves to. Every key is locked: two owners that share any key exclude each
//! other. The name as given is held for the owner's whole life; a resolved key only while the
//! owner is connected through it: a lost link [lets go](PortLock::let_go_of_devices) of the
//! devices, and each connect [refreshes](PortLock::refresh) the keys to what the name resolves
//! to then. A `/dev/pts/N` or `/dev/ttyUSB0` is reused by the next pty or adapter plugged in,
//! which is another robot; a pipeline waiting for its unplugged robot must not keep that one
//! from its own pipeline. The price: while the first pipeline reconnects, a second one that
//! names the *device* rather than the first one's name is not kept out by the lock (the
//! serial port's own flock still refuses it while the first is connected).
//!
//! **A killed owner**: the kernel drops an flock with its last descriptor, so the lock of a
//! `kill -9`ed pipeline is free at once; its file, left behind, is taken over (the pid in it is
//! only for the message, never trusted as a lock).

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};

use crate::{Endpoint, SerialError};

/// An exclusive claim on a robot's port or address, held until dropped (or the process dies).
#[derive(Debug)]
pub struct PortLock {
    owner: String,
    /// The key of the name as given, held for life.
    given: Option<String>,
    /// (key, lock file, its locked descriptor), sorted by key.
    files: Vec<(String, PathBuf, File)>,
}

impl PortLock {
    /// Claims `endpoint` for `owner` (e.g. `pipeline tmaze-robot`), or fails with
    /// [`SerialError::InUse`] naming the port and who holds it.
    pub fn acquire(endpoint: &Endpoint, owner: &str) -> Result<PortLock, SerialError> {
        let mut lock = PortLock {
            owner: owner.to_string(),
            given: None,
            files: Vec::new(),
        };
        // On a refusal, ours so far are released by the drop of `lock`.
        lock.refresh(endpoint)?;
        Ok(lock)
    }

    /// Brings the claim up to the names `endpoint` goes by now (module docs): keys it no
    /// longer resolves to are let go, new ones taken. A new key another owner holds is
    /// [`SerialError::InUse`]; the claim is then as it was, less the keys let go.
    pub fn refresh(&mut self, endpoint: &Endpoint) -> Result<(), SerialError> {
        let now = keys(endpoint);
        self.given = Some(given_key(endpoint));
        self.keep_only(|key| now.iter().any(|k| k == key));
        let dir = lock_dir();
        for key in now {
            if self.files.iter().any(|(k, ..)| *k == key) {
                continue;
            }
            let path = dir.join(file_name(&key));
            match locked(&path).map_err(|reason| SerialError::Lock {
                path: path.display().to_string(),
                reason,
            })? {
                Ok(mut file) => {
                    // Who holds it, for the message a second owner gets.
                    let _ = file.set_len(0);
                    let _ = file.rewind();
                    let _ = write!(file, "pid {} {}", std::process::id(), self.owner);
                    let _ = file.flush();
                    self.files.push((key, path, file));
                }
                Err(file) => {
                    return Err(SerialError::InUse {
                        endpoint: endpoint.to_string(),
                        holder: holder(file),
                        lock: path.display().to_string(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Lets go of every key but the name as given: the link is lost, and the device it went
    /// through may be the next robot's by the time it comes back (module docs).
    pub fn let_go_of_devices(&mut self) {
        let given = self.given.clone();
        self.keep_only(|key| given.as_deref() == Some(key));
    }

    /// Lets go of (and removes the files of) the keys `keep` says no to.
    fn keep_only(&mut self, keep: impl Fn(&str) -> bool) {
        self.files.retain(|(key, path, _)| {
            let kept = keep(key);
            if !kept {
                let _ = std::fs::remove_file(path);
            }
            kept
        });
    }

    /// The lock files held.
    pub fn paths(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|(_, p, _)| p.as_path())
    }
}

impl Drop for PortLock {
    fn drop(&mut self) {
        // Removed while still held: whoever opened it meanwhile finds it gone once it has the
        // lock and opens the path again (`locked`), so no lock files of idle robots stay.
        for (_, path, _) in &self.files {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The directory of the lock files (module docs).
pub fn lock_dir() -> PathBuf {
    let writable = |p: &Path| {
        let Ok(c) = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()) else {
            return false;
        };
        // SAFETY: a NUL-terminated path that lives for the call.
        p.is_dir() && unsafe { libc::access(c.as_ptr(), libc::W_OK | libc::X_OK) } == 0
    };
    let run_lock = Path::new("/run/lock");
    if writable(run_lock) {
        return run_lock.to_path_buf();
    }
    if let Some(xdg) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        if xdg.is_absolute() && writable(&xdg) {
            return xdg;
        }
    }
    PathBuf::from("/tmp")
}

/// The key of the name `endpoint` is given by.
fn given_key(endpoint: &Endpoint) -> String {
    match endpoint {
        Endpoint::Serial { port, .. } => {
            let given = std::path::absolute(port).unwrap_or_else(|_| port.clone());
            format!("serial:{}", given.display())
        }
        Endpoint::Tcp { address } => format!("tcp:{}", address.to_ascii_lowercase()),
    }
}

/// The names the robot at `endpoint` goes by (module docs), without duplicates.
fn keys(endpoint: &Endpoint) -> Vec<String> {
    let mut keys = vec![given_key(endpoint)];
    match endpoint {
        Endpoint::Serial { port, .. } => {
            if let Ok(real) = std::fs::canonicalize(port) {
                keys.push(format!("serial:{}", real.display()));
            }
        }
        Endpoint::Tcp { address } => {
            use std::net::ToSocketAddrs;
            if let Ok(addrs) = address.to_socket_addrs() {
                keys.extend(addrs.map(|a| format!("tcp:{a}")));
            }
        }
    }
    // Sorted: two owners take shared keys in the same order.
    keys.sort();
    keys.dedup();
    keys
}

/// `serial:/dev/ttyUSB0` → `engram-robot-serial_dev_ttyUSB0-<crc>.lock`: readable, and the
/// CRC of the exact key keeps two keys that read alike apart.
fn file_name(key: &str) -> String {
    let readable: String = key
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(100)
        .collect();
    format!(
        "engram-robot-{readable}-{:08x}.lock",
        crc32fast::hash(key.as_bytes())
    )
}

/// Opens `path` and takes a non-blocking exclusive flock on the file the path names *now*
/// (a holder removes its file when it lets go: a file opened just before is let go and the
/// path opened again). `Ok(Err(file))`: someone else holds it.
fn locked(path: &Path) -> Result<Result<File, File>, String> {
    use std::os::unix::fs::MetadataExt as _;
    loop {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| format!("cannot open it: {e}"))?;
        // SAFETY: a valid descriptor, owned by `file` for the call.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                return Ok(Err(file));
            }
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(format!("cannot lock it: {e}"));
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

/// What the holder wrote (`pid 123 pipeline x`), given a moment to write it.
fn holder(mut file: File) -> String {
    for _ in 0..50 {
        let mut text = String::new();
        let _ = file.rewind();
        let _ = file.read_to_string(&mut text);
        if !text.trim().is_empty() {
            return text.trim().to_string();
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    "a process that has not written its name yet".into()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serial(p: &str) -> Endpoint {
        Endpoint::Serial {
            port: p.into(),
            baud: 115_200,
        }
    }

    #[test]
    fn a_second_claim_is_refused_naming_the_port_and_the_holder_until_the_first_lets_go() {
        let at = serial(&format!(
            "/nonexistent/engram-lock-test-{}",
            std::process::id()
        ));
        let first = PortLock::acquire(&at, "pipeline one").unwrap();
        // flock excludes two descriptors of one process too: the refusal is the kernel's.
        let e = PortLock::acquire(&at, "pipeline two")
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/engram-lock-test"), "{e}");
        assert!(
            e.contains(&format!("pid {} pipeline one", std::process::id())),
            "{e}"
        );
        let paths: Vec<PathBuf> = first.paths().map(Path::to_path_buf).collect();
        drop(first);
        assert!(paths.iter().all(|p| !p.exists()), "its files go with it");
        PortLock::acquire(&at, "pipeline two").unwrap();
    }

    #[test]
    fn a_link_and_the_device_it_names_are_one_robot() {
        let dir = std::env::temp_dir().join(format!("engram-lock-link-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dev = dir.join("ttyFAKE0");
        std::fs::write(&dev, b"").unwrap();
        let link = dir.join("by-id");
        std::os::unix::fs::symlink(&dev, &link).unwrap();
        let _a = PortLock::acquire(&serial(link.to_str().unwrap()), "a").unwrap();
        assert!(PortLock::acquire(&serial(dev.to_str().unwrap()), "b").is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A scratch folder with a stand-in device `pts0` and a link `mine` to it.
    fn device_and_link(tag: &str) -> (PathBuf, PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("engram-lock-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dev = dir.join("pts0");
        std::fs::write(&dev, b"").unwrap();
        let mine = dir.join("mine");
        std::os::unix::fs::symlink(&dev, &mine).unwrap();
        (dir, dev, mine)
    }

    /// The CI failure of 2026-12-20: a pipeline waiting for its unplugged emulator kept the
    /// `/dev/pts/N` that the next emulator got, and that emulator's pipeline was refused.
    #[test]
    fn a_device_the_link_no_longer_names_is_let_go_at_the_refresh() {
        let (dir, dev, mine) = device_and_link("reuse");
        let mut a = PortLock::acquire(&serial(mine.to_str().unwrap()), "a").unwrap();
        // My robot unplugged: its link dangles; pts0 goes to another robot with its own link.
        std::fs::remove_file(&mine).unwrap();
        let theirs = dir.join("theirs");
        std::os::unix::fs::symlink(&dev, &theirs).unwrap();
        assert!(PortLock::acquire(&serial(theirs.to_str().unwrap()), "b").is_err());
        a.refresh(&serial(mine.to_str().unwrap())).unwrap();
        let b = PortLock::acquire(&serial(theirs.to_str().unwrap()), "b").unwrap();
        // My name stays mine while I wait; and my robot back on the taken device is refused.
        assert!(PortLock::acquire(&serial(mine.to_str().unwrap()), "c").is_err());
        std::os::unix::fs::symlink(&dev, &mine).unwrap();
        let e = a.refresh(&serial(mine.to_str().unwrap())).unwrap_err();
        assert!(e.to_string().contains("pid"), "{e}");
        drop(b);
        a.refresh(&serial(mine.to_str().unwrap())).unwrap();
        assert_eq!(a.paths().count(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The CI failure of 2026-12-24: the killed emulator's link still named `/dev/pts/N` when
    /// the next test's emulator got that device, and the waiting pipeline kept it until its next
    /// attempt. A lost link lets go of the device at once; the name stays held.
    #[test]
    fn a_lost_link_lets_go_of_the_device_and_keeps_the_name() {
        let (dir, dev, mine) = device_and_link("lost");
        let mut a = PortLock::acquire(&serial(mine.to_str().unwrap()), "a").unwrap();
        assert!(PortLock::acquire(&serial(dev.to_str().unwrap()), "b").is_err());
        a.let_go_of_devices();
        assert_eq!(a.paths().count(), 1);
        let b = PortLock::acquire(&serial(dev.to_str().unwrap()), "b").unwrap();
        assert!(PortLock::acquire(&serial(mine.to_str().unwrap()), "c").is_err());
        // Back while b has the device: refused, and tried again once b lets go.
        assert!(a.refresh(&serial(mine.to_str().unwrap())).is_err());
        drop(b);
        a.refresh(&serial(mine.to_str().unwrap())).unwrap();
        assert_eq!(a.paths().count(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_host_name_and_its_address_are_one_robot() {
        let _a = PortLock::acquire(
            &Endpoint::Tcp {
                address: "localhost:1".into(),
            },
            "a",
        )
        .unwrap();
        let e = PortLock::acquire(
            &Endpoint::Tcp {
                address: "127.0.0.1:1".into(),
            },
            "b",
        )
        .unwrap_err();
        assert!(e.to_string().contains("127.0.0.1:1"), "{e}");
    }

    #[test]
    fn lock_file_names_are_plain_and_distinct() {
        let a = file_name("serial:/dev/tty_USB0");
        let b = file_name("serial:/dev/tty/USB0");
        assert_ne!(a, b);
        assert!(a.starts_with("engram-robot-serial__dev_tty_USB0-"), "{a}");
        assert!(!a.contains('/'));
    }
}
