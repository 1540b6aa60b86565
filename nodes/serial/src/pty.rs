//! A pseudo-terminal whose slave end is reachable at a path of the caller's choice (a symlink
//! to `/dev/pts/N`, removed again on drop), standing in for a robot's USB serial device.

use std::ffi::CStr;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};

use crate::SerialError;

/// The robot's end of a pty (the master), with its slave linked at `link`.
#[derive(Debug)]
pub struct Pty {
    master: OwnedFd,
    /// Held open so the master never sees a hangup while no host is attached (reads would
    /// fail with EIO and polls return at once).
    _slave: OwnedFd,
    slave_path: PathBuf,
    link: PathBuf,
}

fn os(what: &str) -> SerialError {
    SerialError::Emulator(format!("{what}: {}", std::io::Error::last_os_error()))
}

impl Pty {
    /// Opens a raw pty and links its slave at `link`. An existing symlink at `link` (a previous
    /// emulator's, killed) is replaced; any other file there is refused.
    pub fn open(link: &Path) -> Result<Pty, SerialError> {
        let (mut m, mut s) = (-1, -1);
        // SAFETY: openpty writes two fds into the ints it is given; name/termios/winsize may
        // be null.
        if unsafe {
            libc::openpty(
                &mut m,
                &mut s,
                std::ptr::null_mut(),
                std::ptr::null(),
                std::ptr::null(),
            )
        } != 0
        {
            return Err(os("openpty"));
        }
        // SAFETY: both fds were just returned by openpty and are owned by nobody else.
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(m), OwnedFd::from_raw_fd(s)) };
        // Raw: no echo, no line discipline, every byte (0x00, ^C, \n) passes unchanged.
        // SAFETY: termios is plain data; tcgetattr fills it before cfmakeraw/tcsetattr use it.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(slave.as_raw_fd(), &mut t) != 0 {
                return Err(os("tcgetattr"));
            }
            libc::cfmakeraw(&mut t);
            if libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t) != 0 {
                return Err(os("tcsetattr"));
            }
            let flags = libc::fcntl(master.as_raw_fd(), libc::F_GETFL);
            if flags < 0
                || libc::fcntl(master.as_raw_fd(), libc::F_SETFL, flags | libc::O_NONBLOCK) != 0
            {
                return Err(os("fcntl O_NONBLOCK"));
            }
        }
        // ttyname_r, not ttyname: ttyname's static buffer is shared by every thread, and two
        // emulators opened at once (parallel tests) read each other's name, or an empty one.
        let mut buf = [0 as libc::c_char; 256];
        // SAFETY: ttyname_r writes a NUL-terminated name of at most `buf.len()` bytes into buf.
        let rc = unsafe { libc::ttyname_r(slave.as_raw_fd(), buf.as_mut_ptr(), buf.len()) };
        if rc != 0 {
            return Err(SerialError::Emulator(format!(
                "ttyname_r: {}",
                std::io::Error::from_raw_os_error(rc)
            )));
        }
        // SAFETY: on success buf holds a NUL-terminated string.
        let slave_path = PathBuf::from(
            unsafe { CStr::from_ptr(buf.as_ptr()) }
                .to_string_lossy()
                .into_owned(),
        );
        match std::fs::symlink_metadata(link) {
            Ok(m) if m.file_type().is_symlink() => {
                std::fs::remove_file(link).map_err(|e| {
                    SerialError::Emulator(format!("replacing the link {}: {e}", link.display()))
                })?;
            }
            Ok(_) => {
                return Err(SerialError::Emulator(format!(
                    "{} exists and is not a symlink; refusing to replace it",
                    link.display()
                )))
            }
            Err(_) => {}
        }
        std::os::unix::fs::symlink(&slave_path, link).map_err(|e| {
            SerialError::Emulator(format!(
                "linking {} to {}: {e}",
                link.display(),
                slave_path.display()
            ))
        })?;
        Ok(Pty {
            master,
            _slave: slave,
            slave_path,
            link: link.to_path_buf(),
        })
    }

    /// The slave device (`/dev/pts/N`).
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    /// The master fd (non-blocking).
    pub fn fd(&self) -> i32 {
        self.master.as_raw_fd()
    }
}

impl Drop for Pty {
    fn drop(&mut self) {
        // Only our own link: another emulator may have replaced it meanwhile.
        if std::fs::read_link(&self.link).is_ok_and(|t| t == self.slave_path) {
            let _ = std::fs::remove_file(&self.link);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Caught in CI as "linking … to : No such file or directory": with `ttyname`'s shared
    /// buffer, ptys opened at once on several threads could get an empty or another's name.
    #[test]
    fn ptys_opened_on_many_threads_at_once_each_link_their_own_slave() {
        /// Removes the directory when dropped, also when the test fails.
        struct Scratch(std::path::PathBuf);
        impl Drop for Scratch {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let dir =
            std::env::temp_dir().join(format!("engram-test-pty-threads-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let _scratch = Scratch(dir.clone());
        let barrier = std::sync::Arc::new(std::sync::Barrier::new(8));
        let handles: Vec<_> = (0..8)
            .map(|i| {
                let (dir, barrier) = (dir.clone(), barrier.clone());
                std::thread::spawn(move || {
                    let mut names = Vec::new();
                    // Once at the start: a thread that fails must not leave the others waiting.
                    barrier.wait();
                    for k in 0..25 {
                        let link = dir.join(format!("pty-{i}-{k}"));
                        let pty = Pty::open(&link).unwrap();
                        let target = std::fs::read_link(&link).unwrap();
                        assert_eq!(target, pty.slave_path);
                        assert!(target.starts_with("/dev/pts/"), "{target:?}");
                        names.push(target);
                        drop(pty);
                        let _ = std::fs::remove_file(&link);
                    }
                    names
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap();
        }
    }
}
