//! Live UDP: a socket bound for a radar feed, unicast or multicast (joined on a chosen
//! interface), read with a timeout so the caller can look at its termination flag between
//! reads.

use super::spec::UdpSpec;
use super::SourceError;
use socket2::{Domain, Protocol, SockAddr, Socket, Type};
use std::io::ErrorKind;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::Duration;

/// Receive buffer asked of the kernel: a few seconds of a busy radar feed, so a consumer
/// that stalls briefly loses nothing (Linux caps it at net.core.rmem_max).
pub const RECEIVE_BUFFER_BYTES: usize = 4 << 20;
/// Largest UDP payload.
const MAX_UDP_PAYLOAD: usize = 65_535;
/// Shortest read timeout used (std and the kernel refuse a zero timeout).
const MIN_TIMEOUT: Duration = Duration::from_millis(1);

/// A UDP socket receiving one feed.
#[derive(Debug)]
pub struct UdpReceiver {
    socket: UdpSocket,
    spec: UdpSpec,
    buf: Vec<u8>,
    timeout: Option<Duration>,
}

fn io_err(spec: &UdpSpec, what: &'static str) -> impl FnOnce(std::io::Error) -> SourceError {
    let spec = spec.to_string();
    move |cause| SourceError::Socket { spec, what, cause }
}

impl UdpReceiver {
    /// Binds the socket: to `GROUP:PORT` with SO_REUSEADDR and a membership of the group on
    /// `iface` for a multicast group (several publishers, one per radar, can then share a
    /// feed that carries several radars); to `ADDR:PORT` otherwise (exclusively: two
    /// receivers of one unicast port would each get only part of the datagrams).
    pub fn open(spec: &UdpSpec) -> Result<Self, SourceError> {
        let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
            .map_err(io_err(spec, "creating the socket"))?;
        // Best effort: a smaller buffer still works, it only holds less.
        let _ = socket.set_recv_buffer_size(RECEIVE_BUFFER_BYTES);
        if spec.is_multicast() {
            socket
                .set_reuse_address(true)
                .map_err(io_err(spec, "setting SO_REUSEADDR"))?;
            // Bound to the group, the socket gets only that group's datagrams (bound to
            // 0.0.0.0 it would get every group any socket of the host joined on the port).
            let bind = if cfg!(unix) {
                spec.addr
            } else {
                Ipv4Addr::UNSPECIFIED
            };
            socket
                .bind(&SockAddr::from(SocketAddrV4::new(bind, spec.port)))
                .map_err(io_err(spec, "binding"))?;
            let iface = spec.iface.unwrap_or(Ipv4Addr::UNSPECIFIED);
            socket
                .join_multicast_v4(&spec.addr, &iface)
                .map_err(io_err(spec, "joining the multicast group"))?;
        } else {
            if spec.iface.is_some() {
                return Err(SourceError::BadSpec {
                    spec: spec.to_string(),
                    reason: "iface is for multicast groups; for unicast give the local address to bind as ADDR".into(),
                });
            }
            socket
                .bind(&SockAddr::from(spec.socket_addr()))
                .map_err(io_err(spec, "binding"))?;
        }
        Ok(UdpReceiver {
            socket: socket.into(),
            spec: *spec,
            buf: vec![0; MAX_UDP_PAYLOAD],
            timeout: None,
        })
    }

    /// The bound address (with the port the kernel chose when the spec said port 0).
    pub fn local_addr(&self) -> Option<SocketAddrV4> {
        match self.socket.local_addr() {
            Ok(SocketAddr::V4(a)) => Some(a),
            _ => None,
        }
    }

    /// What the kernel granted for the receive buffer, bytes.
    pub fn receive_buffer_bytes(&self) -> Option<usize> {
        socket2::SockRef::from(&self.socket).recv_buffer_size().ok()
    }

    /// Waits up to `timeout` for one datagram: `Ok(None)` when none came (or a signal
    /// interrupted the wait, so the caller can check its termination flag).
    pub fn recv(&mut self, timeout: Duration) -> Result<Option<Vec<u8>>, SourceError> {
        let timeout = timeout.max(MIN_TIMEOUT);
        if self.timeout != Some(timeout) {
            self.socket
                .set_read_timeout(Some(timeout))
                .map_err(io_err(&self.spec, "setting the read timeout"))?;
            self.timeout = Some(timeout);
        }
        match self.socket.recv_from(&mut self.buf) {
            Ok((n, _from)) => Ok(Some(self.buf[..n].to_vec())),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(io_err(&self.spec, "receiving")(e)),
        }
    }
}

/// A socket to send to `spec`'s destination: multicast leaves by `iface` (default: the
/// kernel's choice by route) with TTL `ttl` (default 1) and is looped back to receivers on
/// this host; unicast is sent from `iface` when given.
pub(crate) fn sender(spec: &UdpSpec) -> Result<UdpSocket, SourceError> {
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
        .map_err(io_err(spec, "creating the socket"))?;
    let local = if spec.is_multicast() {
        Ipv4Addr::UNSPECIFIED
    } else {
        spec.iface.unwrap_or(Ipv4Addr::UNSPECIFIED)
    };
    socket
        .bind(&SockAddr::from(SocketAddrV4::new(local, 0)))
        .map_err(io_err(spec, "binding"))?;
    if spec.is_multicast() {
        if let Some(iface) = spec.iface {
            socket
                .set_multicast_if_v4(&iface)
                .map_err(io_err(spec, "choosing the multicast interface"))?;
        }
        socket
            .set_multicast_loop_v4(true)
            .map_err(io_err(spec, "enabling multicast loopback"))?;
        socket
            .set_multicast_ttl_v4(spec.ttl.unwrap_or(1))
            .map_err(io_err(spec, "setting the multicast TTL"))?;
    }
    Ok(socket.into())
}
