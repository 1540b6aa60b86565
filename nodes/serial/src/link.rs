//! [`Link`]: a byte pipe to a robot, over a serial port (the `serialport` crate) or a TCP
//! socket, with a read timeout. [`Endpoint`] says which and where.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::time::Duration;

use serialport::SerialPort as _;

use crate::SerialError;

const IN_USE: &str =
    "the port is in use by another process (is a pipeline already running on this robot?)";

/// Where the robot is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial port (`/dev/ttyUSB0`, a pty) at a baud rate.
    Serial {
        /// The device path.
        port: PathBuf,
        /// Bits per second (ignored by ptys and USB CDC devices, which run at full speed).
        baud: u32,
    },
    /// A TCP socket (a robot on Wi-Fi), `host:port`.
    Tcp {
        /// `host:port`.
        address: String,
    },
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Serial { port, baud } => write!(f, "{} ({baud} baud)", port.display()),
            Endpoint::Tcp { address } => write!(f, "tcp://{address}"),
        }
    }
}

enum Inner {
    Serial(serialport::TTYPort),
    Tcp(TcpStream),
}

/// An open connection to a robot.
pub struct Link {
    inner: Inner,
    name: String,
}

impl std::fmt::Debug for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Link({})", self.name)
    }
}

/// What one read gave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadOutcome {
    /// This many bytes arrived.
    Data(usize),
    /// Nothing within the timeout.
    Timeout,
}

impl Link {
    /// Opens `endpoint`; a TCP connect waits at most `timeout`.
    pub fn open(endpoint: &Endpoint, timeout: Duration) -> Result<Link, SerialError> {
        let name = endpoint.to_string();
        let fail = |reason: String| SerialError::Open {
            endpoint: name.clone(),
            reason,
        };
        let inner = match endpoint {
            Endpoint::Serial { port, baud } => {
                let path = port
                    .to_str()
                    .ok_or_else(|| fail("the path is not UTF-8".into()))?;
                let p = serialport::new(path, *baud)
                    .timeout(Duration::from_millis(10))
                    .open_native()
                    .map_err(|e| {
                        // serialport holds an exclusive flock on an open port: another
                        // process has it (one host per robot).
                        fail(
                            if e.kind() == serialport::ErrorKind::NoDevice
                                && e.description.contains("exclusive")
                            {
                                IN_USE.into()
                            } else {
                                e.to_string()
                            },
                        )
                    })?;
                // What the robot sent before this host listened (frames of a dead session).
                let _ = p.clear(serialport::ClearBuffer::Input);
                Inner::Serial(p)
            }
            Endpoint::Tcp { address } => {
                use std::net::ToSocketAddrs;
                let addrs: Vec<_> = address
                    .to_socket_addrs()
                    .map_err(|e| fail(format!("cannot resolve the address: {e}")))?
                    .collect();
                let mut last = String::from("the address resolves to nothing");
                let mut stream = None;
                for a in addrs {
                    match TcpStream::connect_timeout(&a, timeout) {
                        Ok(s) => {
                            stream = Some(s);
                            break;
                        }
                        Err(e) => last = e.to_string(),
                    }
                }
                let s = stream.ok_or_else(|| fail(last))?;
                // Motor commands are small and late ones are worthless: no Nagle delay.
                let _ = s.set_nodelay(true);
                Inner::Tcp(s)
            }
        };
        Ok(Link { inner, name })
    }

    /// Reads what has arrived into `buf`, waiting at most `timeout` for the first byte. A closed
    /// or broken link is an error.
    pub fn read(&mut self, buf: &mut [u8], timeout: Duration) -> Result<ReadOutcome, SerialError> {
        let timeout = timeout.max(Duration::from_millis(1));
        let r = match &mut self.inner {
            Inner::Serial(p) => {
                let _ = p.set_timeout(timeout);
                p.read(buf)
            }
            Inner::Tcp(s) => {
                let _ = s.set_read_timeout(Some(timeout));
                s.read(buf)
            }
        };
        match r {
            Ok(0) => Err(self.io_error("the robot closed the link".into())),
            Ok(n) => Ok(ReadOutcome::Data(n)),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                Ok(ReadOutcome::Timeout)
            }
            Err(e) => Err(self.io_error(e.to_string())),
        }
    }

    /// Writes all of `bytes`.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), SerialError> {
        let r = match &mut self.inner {
            Inner::Serial(p) => {
                let _ = p.set_timeout(Duration::from_millis(200));
                p.write_all(bytes)
            }
            Inner::Tcp(s) => s.write_all(bytes),
        };
        r.map_err(|e| self.io_error(e.to_string()))
    }

    fn io_error(&self, reason: String) -> SerialError {
        SerialError::Io {
            endpoint: self.name.clone(),
            reason,
        }
    }
}
