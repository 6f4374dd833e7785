//! The protocol over a serial line, for a microcontroller I/O board: each protocol message
//! (the UDP datagram's bytes, CRC-32 included, [`crate::protocol`]) COBS-encoded and ended by
//! a zero byte (docs/runtime.md, "Serial line"). COBS removes every zero from the message, so
//! a zero always ends a frame and a receiver that starts mid-stream or loses bytes is back in
//! step at the next one; the CRC-32 inside catches what framing cannot. What is counted, held
//! and stopped is [`crate::link`]'s, shared with UDP.
//!
//! The device is opened raw (`cfmakeraw`: no echo, no line editing, 8N1, no flow control),
//! non-blocking, at one of the standard baud rates. The HIL server can make a
//! pseudo-terminal pair and serve on its master side, so the runtime talks to it on the
//! slave side as to a board's USB serial port.

use crate::clock::{now_ns, sleep_until};
use crate::hal::{HwError, ServedArm};
use crate::link::{self, LinkIo, ServerOptions, ServerStats, Transport};
use crate::protocol::MAX_MESSAGE;
use std::ffi::CString;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};

/// Longest COBS encoding of a protocol message, bytes (without the zero that ends it).
pub const MAX_ENCODED: usize = MAX_MESSAGE + MAX_MESSAGE.div_ceil(254);
/// Longest frame on the wire: the encoding and its zero.
pub const MAX_FRAME: usize = MAX_ENCODED + 1;
/// Default line rate, baud: a 7-joint measurement frame (198 bytes, 1980 bits with start
/// and stop bits) fits in 1 ms.
pub const DEFAULT_BAUD: u32 = 2_000_000;

/// The baud rates a Linux tty takes without custom divisors, with their termios codes.
const BAUDS: [(u32, libc::speed_t); 18] = [
    (9600, libc::B9600),
    (19200, libc::B19200),
    (38400, libc::B38400),
    (57600, libc::B57600),
    (115_200, libc::B115200),
    (230_400, libc::B230400),
    (460_800, libc::B460800),
    (500_000, libc::B500000),
    (576_000, libc::B576000),
    (921_600, libc::B921600),
    (1_000_000, libc::B1000000),
    (1_152_000, libc::B1152000),
    (1_500_000, libc::B1500000),
    (2_000_000, libc::B2000000),
    (2_500_000, libc::B2500000),
    (3_000_000, libc::B3000000),
    (3_500_000, libc::B3500000),
    (4_000_000, libc::B4000000),
];

/// The baud rates accepted, for messages.
pub fn valid_bauds() -> String {
    BAUDS.iter().map(|(b, _)| b.to_string()).collect::<Vec<_>>().join(", ")
}

/// Frames `msg`: its COBS encoding and a zero, into `out` (at least [`MAX_FRAME`] bytes;
/// `msg` at most [`MAX_MESSAGE`]). Returns the frame's length.
pub fn encode_frame(msg: &[u8], out: &mut [u8]) -> usize {
    let n = cobs::encode(msg, out);
    out[n] = 0;
    n + 1
}

/// Cuts a byte stream into frames at each zero and decodes them. Allocation-free; any byte
/// sequence is accepted without panicking.
#[derive(Debug, Clone)]
pub struct Deframer {
    frame: [u8; MAX_ENCODED],
    len: usize,
    overflow: bool,
}

impl Default for Deframer {
    fn default() -> Self {
        Deframer { frame: [0; MAX_ENCODED], len: 0, overflow: false }
    }
}

impl Deframer {
    /// Takes one byte. At a zero that ends a frame: the decoded message in `out` (at least
    /// [`MAX_ENCODED`] bytes) and its length, or `Some(0)` if the frame was no valid COBS or
    /// longer than any message (the protocol's decoder then counts it corrupt). Zeros with
    /// nothing before them (a sender's resynchronising zero) end no frame: `None`.
    pub fn push(&mut self, byte: u8, out: &mut [u8]) -> Option<usize> {
        if byte != 0 {
            if self.len < MAX_ENCODED {
                self.frame[self.len] = byte;
                self.len += 1;
            } else {
                self.overflow = true;
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.len = 0;
        self.overflow = false;
        if overflow {
            return Some(0);
        }
        if len == 0 {
            return None;
        }
        Some(cobs::decode(&self.frame[..len], out).map_or(0, |r| r.frame_size()))
    }
}

/// The termios code of `baud`, or a message listing the valid ones.
pub fn baud_code(baud: u32) -> Result<libc::speed_t, String> {
    BAUDS.iter().find(|(b, _)| *b == baud).map(|(_, c)| *c).ok_or_else(|| format!("baud {baud}: expected one of {}", valid_bauds()))
}

fn os_error(what: &str) -> String {
    format!("{what}: {}", std::io::Error::last_os_error())
}

/// Raw mode (no echo, no line editing, 8N1, no flow control), `baud`, reads that never wait.
fn make_raw(fd: RawFd, baud: libc::speed_t) -> Result<(), String> {
    // SAFETY: `t` is a plain struct filled by tcgetattr on a valid fd before use.
    unsafe {
        let mut t: libc::termios = core::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) != 0 {
            return Err(os_error("not a serial device (tcgetattr)"));
        }
        libc::cfmakeraw(&mut t);
        t.c_cflag |= libc::CLOCAL | libc::CREAD;
        t.c_cflag &= !libc::CRTSCTS;
        t.c_cc[libc::VMIN] = 0;
        t.c_cc[libc::VTIME] = 0;
        if libc::cfsetispeed(&mut t, baud) != 0 || libc::cfsetospeed(&mut t, baud) != 0 {
            return Err(os_error("cannot set the baud rate"));
        }
        if libc::tcsetattr(fd, libc::TCSANOW, &t) != 0 {
            return Err(os_error("cannot configure the line (tcsetattr)"));
        }
        libc::tcflush(fd, libc::TCIOFLUSH);
    }
    Ok(())
}

/// A serial line carrying framed protocol messages, either side.
pub struct SerialLink {
    fd: OwnedFd,
    /// The pseudo-terminal's slave side, held open by the server that made it so the line
    /// stays up between runtimes.
    _slave: Option<OwnedFd>,
    name: String,
    rx: [u8; 512],
    rx_at: usize,
    rx_len: usize,
    deframer: Deframer,
    /// The last frame went out in part: the next one starts with a zero, so the peer
    /// drops the torn frame and reads the next one whole.
    torn: bool,
}

impl SerialLink {
    fn with_fd(fd: OwnedFd, slave: Option<OwnedFd>, name: String) -> Self {
        SerialLink { fd, _slave: slave, name, rx: [0; 512], rx_at: 0, rx_len: 0, deframer: Deframer::default(), torn: false }
    }

    /// Bytes the tty has received and not yet given us (`FIONREAD`). Asked before every
    /// `read`: an empty `read` (or `poll`) of a Linux tty waits for the kernel worker that
    /// moves bytes in flight into the tty (`tty_buffer_flush_work`), which on a loaded
    /// machine can take milliseconds; `FIONREAD` does not wait.
    fn queued(&self) -> usize {
        let mut n: libc::c_int = 0;
        // SAFETY: FIONREAD writes one c_int.
        if unsafe { libc::ioctl(self.fd.as_raw_fd(), libc::FIONREAD, &mut n) } != 0 {
            return 0;
        }
        n.max(0) as usize
    }

    /// Opens the device `path` raw at `baud`: a missing, unopenable or non-terminal device
    /// is an error naming it.
    pub fn open(path: &str, baud: u32) -> Result<Self, HwError> {
        let name = format!("serial://{path}");
        let speed = baud_code(baud).map_err(|e| HwError(format!("--io {name}: {e}")))?;
        let c = CString::new(path).map_err(|_| HwError(format!("--io {name}: the path holds a NUL byte")))?;
        // SAFETY: a valid C string; the fd returned is owned below.
        let fd = unsafe { libc::open(c.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK | libc::O_CLOEXEC) };
        if fd < 0 {
            return Err(HwError(format!("--io {name}: {}", os_error("cannot open the device"))));
        }
        // SAFETY: `fd` is a fresh descriptor nobody else owns.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        make_raw(fd.as_raw_fd(), speed).map_err(|e| HwError(format!("--io {name}: {e}")))?;
        Ok(SerialLink::with_fd(fd, None, name))
    }

    /// A pseudo-terminal pair: this link on the master side, the slave's path to open as a
    /// serial device (set raw here, and held open).
    pub fn pty() -> Result<(Self, String), HwError> {
        let err = |w: &str| HwError(format!("--serial pty: {}", os_error(w)));
        // SAFETY: posix_openpt / grantpt / unlockpt / ptsname_r on the fd it returns, with a
        // buffer of the length passed.
        unsafe {
            let m = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC);
            if m < 0 {
                return Err(err("posix_openpt"));
            }
            let master = OwnedFd::from_raw_fd(m);
            if libc::grantpt(m) != 0 || libc::unlockpt(m) != 0 {
                return Err(err("grantpt/unlockpt"));
            }
            let mut buf = [0 as libc::c_char; 128];
            if libc::ptsname_r(m, buf.as_mut_ptr(), buf.len()) != 0 {
                return Err(err("ptsname_r"));
            }
            let path = std::ffi::CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned();
            let flags = libc::fcntl(m, libc::F_GETFL);
            if flags < 0 || libc::fcntl(m, libc::F_SETFL, flags | libc::O_NONBLOCK) != 0 {
                return Err(err("fcntl"));
            }
            let slave = SerialLink::open(&path, DEFAULT_BAUD)?;
            Ok((SerialLink::with_fd(master, Some(slave.fd), format!("serial://{path} (pty master)")), path))
        }
    }
}

impl Transport for SerialLink {
    fn open(&mut self) -> Result<(), HwError> {
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        loop {
            while self.rx_at < self.rx_len {
                let b = self.rx[self.rx_at];
                self.rx_at += 1;
                if let Some(n) = self.deframer.push(b, buf) {
                    return Some(n);
                }
            }
            let ready = self.queued().min(self.rx.len());
            if ready == 0 {
                return None;
            }
            // SAFETY: reads into our own buffer, at most its length.
            let n = unsafe { libc::read(self.fd.as_raw_fd(), self.rx.as_mut_ptr().cast(), ready) };
            if n <= 0 {
                return None;
            }
            self.rx_at = 0;
            self.rx_len = n as usize;
        }
    }

    fn send(&mut self, msg: &[u8]) -> bool {
        let mut frame = [0u8; MAX_FRAME + 1];
        let start = usize::from(!self.torn);
        let len = encode_frame(msg, &mut frame[1..]) + 1;
        // SAFETY: writes from our own buffer of the length given.
        let n = unsafe { libc::write(self.fd.as_raw_fd(), frame[start..].as_ptr().cast(), len - start) };
        self.torn = n > 0 && (n as usize) < len - start;
        n as usize == len - start
    }

    /// Polls [`queued`](Self::queued) every 50 µs rather than `poll`ing the tty, which
    /// would wait for the kernel's flip-buffer worker as `read` does.
    fn wait(&mut self, ns: u64) -> bool {
        let end = now_ns() + ns;
        loop {
            if self.queued() > 0 {
                return true;
            }
            if now_ns() >= end {
                return false;
            }
            sleep_until((now_ns() + 50_000).min(end));
        }
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// A serial line to an I/O board.
pub type SerialIo = LinkIo<SerialLink>;

impl SerialIo {
    /// A backend for `joints` joints on the device `path` at `baud` (opened now, so a bad
    /// device is reported before anything starts).
    pub fn open(path: &str, baud: u32, joints: usize) -> Result<Self, HwError> {
        Ok(LinkIo::over(SerialLink::open(path, baud)?, joints))
    }
}

/// Runs the simulated arm `io` behind the protocol on a serial line ([`link::serve_link`]):
/// `device` is a path opened at `baud`, or `pty` for a new pseudo-terminal pair; `ready`
/// gets the path a runtime opens.
pub fn serve(io: impl ServedArm, opts: &ServerOptions, device: &str, baud: u32, ready: impl FnOnce(&str)) -> Result<ServerStats, HwError> {
    let (mut line, path) = if device == "pty" {
        SerialLink::pty()?
    } else {
        (SerialLink::open(device, baud).map_err(|e| HwError(e.0.replacen("--io ", "--serial ", 1)))?, device.to_string())
    };
    ready(&path);
    link::serve_link(io, &mut line, opts)
}
