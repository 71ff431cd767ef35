//! Live UDP: a socket bound for a radar feed, unicast or multicast (joined on a chosen
//! interface), read on its own thread into a bounded queue, so a publisher that is busy
//! (or paused) never leaves the kernel's buffer to overflow unseen. Every datagram that
//! arrived and was not delivered is counted where it was dropped:
//!
//! - by the kernel, its receive buffer full: the socket's drop counter, which the kernel
//!   attaches to every datagram received (`SO_RXQ_OVFL`, cumulative) and which is read once
//!   more (`SO_MEMINFO`) when the receiver is closed, for the drops after the last datagram;
//! - by the queue, full because its reader lags behind: counted by the receive thread;
//! - in the queue when the receiver is closed (a live source stopped): counted as dropped.
//!
//! `delivered + dropped_by_kernel + dropped_in_queue` = datagrams that reached the socket.

use super::spec::UdpSpec;
use super::SourceError;
use crossbeam::channel::{bounded, Receiver, RecvTimeoutError, TrySendError};
use socket2::{Domain, Protocol, SockAddr, Socket, Type};
use std::io::ErrorKind;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Receive buffer asked of the kernel: a few seconds of a busy radar feed, so a consumer
/// that stalls briefly loses nothing (Linux caps it at net.core.rmem_max).
pub const RECEIVE_BUFFER_BYTES: usize = 4 << 20;
/// Datagrams the queue between the receive thread and the publisher holds (a radar sends
/// a few hundred a second: several seconds of a busy feed).
pub const QUEUE_DATAGRAMS: usize = 8192;
/// Largest UDP payload.
const MAX_UDP_PAYLOAD: usize = 65_535;
/// Shortest read timeout used (std and the kernel refuse a zero timeout).
const MIN_TIMEOUT: Duration = Duration::from_millis(1);
/// How often the receive thread looks at its stop flag when no datagram comes.
const THREAD_POLL: Duration = Duration::from_millis(50);
/// `SK_MEMINFO_DROPS` in `SO_MEMINFO`'s array (linux/sock_diag.h).
const SK_MEMINFO_DROPS: usize = 8;
const SK_MEMINFO_VARS: usize = 9;

/// How a receiver is set up (the defaults in [`UdpOptions::default`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpOptions {
    /// SO_RCVBUF asked of the kernel, bytes (it doubles it, and caps it at rmem_max).
    pub receive_buffer_bytes: usize,
    /// Datagrams the queue holds.
    pub queue_datagrams: usize,
}

impl Default for UdpOptions {
    fn default() -> Self {
        Self {
            receive_buffer_bytes: RECEIVE_BUFFER_BYTES,
            queue_datagrams: QUEUE_DATAGRAMS,
        }
    }
}

/// The drop counts of a receiver (see the module's documentation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UdpDrops {
    /// Datagrams handed to the reader.
    pub delivered: u64,
    /// Dropped by the kernel (receive buffer full).
    pub by_kernel: u64,
    /// Dropped because the queue was full, or left in it when the receiver was closed.
    pub in_queue: u64,
}

#[derive(Debug, Default)]
struct Counters {
    kernel: AtomicU64,
    queue: AtomicU64,
    failure: std::sync::Mutex<Option<std::io::Error>>,
}

/// A UDP socket bound for one feed, not yet read ([`BoundUdp::start`] starts its thread).
#[derive(Debug)]
pub struct BoundUdp {
    socket: UdpSocket,
    spec: UdpSpec,
    queue_datagrams: usize,
}

/// A UDP socket receiving one feed on its own thread.
#[derive(Debug)]
pub struct UdpReceiver {
    spec: UdpSpec,
    local_addr: Option<SocketAddrV4>,
    receive_buffer_bytes: Option<usize>,
    queue: Receiver<Vec<u8>>,
    counters: Arc<Counters>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// A clone of the socket, for its drop counter at the end.
    socket: UdpSocket,
    delivered: u64,
    closed: Option<UdpDrops>,
}

fn io_err(spec: &UdpSpec, what: &'static str) -> impl FnOnce(std::io::Error) -> SourceError {
    let spec = spec.to_string();
    move |cause| SourceError::Socket { spec, what, cause }
}

/// The socket's drop counter now (`SO_MEMINFO`), `None` where the kernel lacks it.
fn kernel_drops_now(socket: &UdpSocket) -> Option<u64> {
    let mut info = [0u32; SK_MEMINFO_VARS];
    let mut len = std::mem::size_of_val(&info) as libc::socklen_t;
    // SAFETY: getsockopt(2) into a buffer of `len` bytes that we own.
    let rc = unsafe {
        libc::getsockopt(
            socket.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_MEMINFO,
            info.as_mut_ptr().cast(),
            &mut len,
        )
    };
    (rc == 0 && len as usize > SK_MEMINFO_DROPS * 4).then(|| u64::from(info[SK_MEMINFO_DROPS]))
}

/// One datagram into `buf` with the kernel's cumulative drop counter (`SO_RXQ_OVFL`) when
/// the kernel attached it.
fn recv_with_drops(socket: &UdpSocket, buf: &mut [u8]) -> std::io::Result<(usize, Option<u32>)> {
    let mut iov = libc::iovec {
        iov_base: buf.as_mut_ptr().cast(),
        iov_len: buf.len(),
    };
    // Room for one u32 control message (CMSG_SPACE(4) is at most 24 bytes on Linux).
    let mut control = [0u64; 8];
    // SAFETY: an all-zero msghdr is valid; the pointers set below outlive the call.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_iov = &mut iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.as_mut_ptr().cast();
    msg.msg_controllen = std::mem::size_of_val(&control) as _;
    // SAFETY: recvmsg(2) on our socket with buffers we own.
    let n = unsafe { libc::recvmsg(socket.as_raw_fd(), &mut msg, 0) };
    if n < 0 {
        return Err(std::io::Error::last_os_error());
    }
    let mut drops = None;
    // SAFETY: the CMSG_* walk stays within msg_control/msg_controllen as the kernel set them.
    unsafe {
        let mut cmsg = libc::CMSG_FIRSTHDR(&msg);
        while !cmsg.is_null() {
            if (*cmsg).cmsg_level == libc::SOL_SOCKET && (*cmsg).cmsg_type == libc::SO_RXQ_OVFL {
                drops = Some(std::ptr::read_unaligned(
                    libc::CMSG_DATA(cmsg).cast::<u32>(),
                ));
            }
            cmsg = libc::CMSG_NXTHDR(&msg, cmsg);
        }
    }
    Ok((n as usize, drops))
}

impl BoundUdp {
    /// Binds the socket: to `GROUP:PORT` with SO_REUSEADDR and a membership of the group on
    /// `iface` for a multicast group (several publishers, one per radar, can then share a
    /// feed that carries several radars); to `ADDR:PORT` otherwise (exclusively: two
    /// receivers of one unicast port would each get only part of the datagrams). Datagrams
    /// that arrive before [`start`](Self::start) wait in the kernel's buffer.
    pub fn bind(spec: &UdpSpec, options: UdpOptions) -> Result<Self, SourceError> {
        let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))
            .map_err(io_err(spec, "creating the socket"))?;
        // Best effort: a smaller buffer still works, it only holds less.
        let _ = socket.set_recv_buffer_size(options.receive_buffer_bytes);
        let one: libc::c_int = 1;
        // SAFETY: setsockopt(2) with a c_int option value.
        let rc = unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                libc::SO_RXQ_OVFL,
                (&one as *const libc::c_int).cast(),
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        };
        if rc != 0 {
            return Err(io_err(
                spec,
                "enabling SO_RXQ_OVFL (the kernel's drop counter)",
            )(std::io::Error::last_os_error()));
        }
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
        Ok(BoundUdp {
            socket: socket.into(),
            spec: *spec,
            queue_datagrams: options.queue_datagrams.max(1),
        })
    }

    /// The bound address (with the port the kernel chose when the spec said port 0).
    pub fn local_addr(&self) -> Option<SocketAddrV4> {
        match self.socket.local_addr() {
            Ok(SocketAddr::V4(a)) => Some(a),
            _ => None,
        }
    }

    /// Starts the receive thread.
    pub fn start(self) -> Result<UdpReceiver, SourceError> {
        let spec = self.spec;
        let local_addr = self.local_addr();
        let receive_buffer_bytes = socket2::SockRef::from(&self.socket).recv_buffer_size().ok();
        let kept = self
            .socket
            .try_clone()
            .map_err(io_err(&spec, "duplicating the socket"))?;
        self.socket
            .set_read_timeout(Some(THREAD_POLL))
            .map_err(io_err(&spec, "setting the read timeout"))?;
        let (tx, rx) = bounded::<Vec<u8>>(self.queue_datagrams);
        let counters = Arc::new(Counters::default());
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let counters = counters.clone();
            let stop = stop.clone();
            let socket = self.socket;
            std::thread::Builder::new()
                .name(format!("udp {spec}"))
                .spawn(move || {
                    let mut buf = vec![0u8; MAX_UDP_PAYLOAD];
                    while !stop.load(Ordering::Relaxed) {
                        match recv_with_drops(&socket, &mut buf) {
                            Ok((n, drops)) => {
                                if let Some(d) = drops {
                                    counters.kernel.fetch_max(u64::from(d), Ordering::Relaxed);
                                }
                                match tx.try_send(buf[..n].to_vec()) {
                                    Ok(()) => {}
                                    Err(TrySendError::Full(_)) => {
                                        counters.queue.fetch_add(1, Ordering::Relaxed);
                                    }
                                    Err(TrySendError::Disconnected(_)) => return,
                                }
                            }
                            Err(e)
                                if matches!(
                                    e.kind(),
                                    ErrorKind::WouldBlock
                                        | ErrorKind::TimedOut
                                        | ErrorKind::Interrupted
                                ) => {}
                            Err(e) => {
                                let mut f =
                                    counters.failure.lock().unwrap_or_else(|p| p.into_inner());
                                *f = Some(e);
                                return;
                            }
                        }
                    }
                })
                .map_err(io_err(&spec, "starting the receive thread"))?
        };
        Ok(UdpReceiver {
            spec,
            local_addr,
            receive_buffer_bytes,
            queue: rx,
            counters,
            stop,
            thread: Some(thread),
            socket: kept,
            delivered: 0,
            closed: None,
        })
    }
}

impl UdpReceiver {
    /// Binds (see [`BoundUdp::bind`]) with the default options and starts receiving.
    pub fn open(spec: &UdpSpec) -> Result<Self, SourceError> {
        BoundUdp::bind(spec, UdpOptions::default())?.start()
    }

    /// The bound address (with the port the kernel chose when the spec said port 0).
    pub fn local_addr(&self) -> Option<SocketAddrV4> {
        self.local_addr
    }

    /// What the kernel granted for the receive buffer, bytes.
    pub fn receive_buffer_bytes(&self) -> Option<usize> {
        self.receive_buffer_bytes
    }

    /// Waits up to `timeout` for one datagram: `Ok(None)` when none came. A receive error of
    /// the thread (the socket failed) is returned once the queue is empty.
    pub fn recv(&mut self, timeout: Duration) -> Result<Option<Vec<u8>>, SourceError> {
        if self.closed.is_some() {
            return Ok(None);
        }
        match self.queue.recv_timeout(timeout.max(MIN_TIMEOUT)) {
            Ok(d) => {
                self.delivered += 1;
                Ok(Some(d))
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                let failure = self
                    .counters
                    .failure
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .take();
                match failure {
                    Some(e) => Err(io_err(&self.spec, "receiving")(e)),
                    None => Ok(None),
                }
            }
        }
    }

    /// The drop counts so far (the kernel's as of the last datagram received).
    pub fn drops(&self) -> UdpDrops {
        if let Some(closed) = self.closed {
            return closed;
        }
        UdpDrops {
            delivered: self.delivered,
            by_kernel: self.counters.kernel.load(Ordering::Relaxed),
            in_queue: self.counters.queue.load(Ordering::Relaxed),
        }
    }

    /// Stops the thread; what is still queued is counted as dropped, and the kernel's
    /// counter read once more. The final counts.
    pub fn close(&mut self) -> UdpDrops {
        if let Some(closed) = self.closed {
            return closed;
        }
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let left = self.queue.try_iter().count() as u64;
        let by_kernel = self
            .counters
            .kernel
            .load(Ordering::Relaxed)
            .max(kernel_drops_now(&self.socket).unwrap_or(0));
        let closed = UdpDrops {
            delivered: self.delivered,
            by_kernel,
            in_queue: self.counters.queue.load(Ordering::Relaxed) + left,
        };
        self.closed = Some(closed);
        closed
    }
}

impl Drop for UdpReceiver {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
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
