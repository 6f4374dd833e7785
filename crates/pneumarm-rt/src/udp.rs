//! The protocol over UDP, one message per datagram: the runtime's backend [`UdpIo`] and the
//! hardware-in-the-loop I/O server [`serve`]. What they count, hold and stop is
//! [`crate::link`]'s, shared with the serial line.

use crate::hal::{HwError, ServedArm};
use crate::link::{self, LinkIo, Transport};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::os::fd::AsRawFd;

pub use crate::link::{safe_voltages, Lossy, ServerOptions, ServerStats};

/// The runtime's side: a socket connected to the I/O server.
pub struct UdpClient {
    server: SocketAddr,
    socket: Option<UdpSocket>,
}

impl Transport for UdpClient {
    fn open(&mut self) -> Result<(), HwError> {
        if self.socket.is_some() {
            return Ok(());
        }
        let bind = if self.server.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
        let s = UdpSocket::bind(bind).map_err(|e| HwError(format!("udp: cannot bind: {e}")))?;
        s.connect(self.server).map_err(|e| HwError(format!("udp: cannot reach {}: {e}", self.server)))?;
        s.set_nonblocking(true).map_err(|e| HwError(format!("udp: {e}")))?;
        self.socket = Some(s);
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        self.socket.as_ref()?.recv(buf).ok()
    }

    fn send(&mut self, msg: &[u8]) -> bool {
        self.socket.as_ref().is_some_and(|s| s.send(msg).is_ok())
    }

    fn wait(&mut self, ns: u64) -> bool {
        self.socket.as_ref().is_some_and(|s| link::wait_readable(s.as_raw_fd(), ns))
    }

    fn name(&self) -> String {
        format!("udp://{}", self.server)
    }
}

/// UDP to an I/O server (`pneumarm hil-server` or a lab's board).
pub type UdpIo = LinkIo<UdpClient>;

impl UdpIo {
    /// A backend for `joints` joints talking to `server` ("host:port").
    pub fn new(server: &str, joints: usize) -> Result<Self, HwError> {
        let addr = server
            .to_socket_addrs()
            .map_err(|e| HwError(format!("--io udp://{server}: {e}")))?
            .next()
            .ok_or_else(|| HwError(format!("--io udp://{server}: no address")))?;
        Ok(LinkIo::over(UdpClient { server: addr, socket: None }, joints))
    }
}

/// The server's side: a bound socket answering whoever sent the last valid command.
struct UdpServer {
    socket: UdpSocket,
    last_from: Option<SocketAddr>,
    peer: Option<SocketAddr>,
}

impl Transport for UdpServer {
    fn open(&mut self) -> Result<(), HwError> {
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8]) -> Option<usize> {
        let (len, from) = self.socket.recv_from(buf).ok()?;
        self.last_from = Some(from);
        Some(len)
    }

    fn send(&mut self, msg: &[u8]) -> bool {
        self.peer.is_some_and(|to| self.socket.send_to(msg, to).is_ok())
    }

    fn wait(&mut self, ns: u64) -> bool {
        link::wait_readable(self.socket.as_raw_fd(), ns)
    }

    fn answer_last_sender(&mut self) {
        self.peer = self.last_from;
    }

    fn name(&self) -> String {
        self.socket.local_addr().map_or_else(|_| "udp".into(), |a| format!("udp://{a}"))
    }
}

/// Runs the simulated arm `io` behind the protocol on UDP at `opts.bind`
/// ([`link::serve_link`]); calls `ready` with the bound address.
pub fn serve(io: impl ServedArm, opts: &ServerOptions, ready: impl FnOnce(SocketAddr)) -> Result<ServerStats, HwError> {
    let socket = UdpSocket::bind(&opts.bind).map_err(|e| HwError(format!("--bind {}: {e}", opts.bind)))?;
    socket.set_nonblocking(true).map_err(|e| HwError(format!("udp: {e}")))?;
    ready(socket.local_addr().map_err(|e| HwError(format!("udp: {e}")))?);
    link::serve_link(io, &mut UdpServer { socket, last_from: None, peer: None }, opts)
}
