//! Where a radar's ASTERIX comes from: `file:PATH`, `pcap:PATH` or
//! `udp://GROUP:PORT[?iface=ADDR]` (the deployment file's `source`).

use super::SourceError;
use std::fmt;
use std::net::{Ipv4Addr, SocketAddrV4};
use std::path::PathBuf;

/// A parsed source.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceSpec {
    /// A raw ASTERIX recording: data blocks back to back.
    File(PathBuf),
    /// A pcap or pcapng capture of the UDP feed (told apart by the file's magic number).
    Pcap(PathBuf),
    /// A live UDP feed.
    Udp(UdpSpec),
}

/// `udp://ADDR:PORT[?iface=ADDR][&ttl=N]`, IPv4.
///
/// Receiving: a multicast `ADDR` (224.0.0.0/4) is a group, joined on interface `iface` (the
/// address of a local interface; default: the kernel's choice by route); any other `ADDR` is
/// the local address to bind (`0.0.0.0` for all interfaces), and `iface` is refused.
/// Sending: `ADDR:PORT` is the destination; `iface` is the interface multicast leaves by
/// (or the local address unicast is sent from), `ttl` the multicast time-to-live (default 1:
/// the local network only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpSpec {
    pub addr: Ipv4Addr,
    pub port: u16,
    pub iface: Option<Ipv4Addr>,
    pub ttl: Option<u32>,
}

impl UdpSpec {
    /// Parses `udp://ADDR:PORT[?iface=ADDR][&ttl=N]`.
    pub fn parse(text: &str) -> Result<Self, SourceError> {
        let bad = |reason: String| SourceError::BadSpec {
            spec: text.to_string(),
            reason,
        };
        let rest = text
            .strip_prefix("udp://")
            .ok_or_else(|| bad("must start with udp://".into()))?;
        let (hostport, query) = match rest.split_once('?') {
            Some((h, q)) => (h, Some(q)),
            None => (rest, None),
        };
        let sock: SocketAddrV4 = hostport.parse().map_err(|_| {
            bad(format!(
                "{hostport:?} is not IPV4:PORT (e.g. 239.255.0.1:8600; names and IPv6 are not supported)"
            ))
        })?;
        let mut spec = UdpSpec {
            addr: *sock.ip(),
            port: sock.port(),
            iface: None,
            ttl: None,
        };
        for pair in query.into_iter().flat_map(|q| q.split('&')) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| bad(format!("query part {pair:?} is not KEY=VALUE")))?;
            match key {
                "iface" if spec.iface.is_none() => {
                    spec.iface = Some(value.parse().map_err(|_| {
                        bad(format!("iface={value:?} is not an IPv4 interface address"))
                    })?)
                }
                "ttl" if spec.ttl.is_none() => {
                    spec.ttl = Some(
                        value
                            .parse::<u32>()
                            .ok()
                            .filter(|t| (1..=255).contains(t))
                            .ok_or_else(|| bad(format!("ttl={value:?} is not within 1..=255")))?,
                    )
                }
                "iface" | "ttl" => return Err(bad(format!("{key} given twice"))),
                _ => {
                    return Err(bad(format!(
                        "unknown parameter {key:?} (known: iface, ttl)"
                    )))
                }
            }
        }
        Ok(spec)
    }

    /// Whether `addr` is a multicast group.
    pub fn is_multicast(&self) -> bool {
        self.addr.is_multicast()
    }

    pub fn socket_addr(&self) -> SocketAddrV4 {
        SocketAddrV4::new(self.addr, self.port)
    }
}

impl fmt::Display for UdpSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "udp://{}:{}", self.addr, self.port)?;
        let mut sep = '?';
        if let Some(i) = self.iface {
            write!(f, "{sep}iface={i}")?;
            sep = '&';
        }
        if let Some(t) = self.ttl {
            write!(f, "{sep}ttl={t}")?;
        }
        Ok(())
    }
}

impl SourceSpec {
    /// Parses `file:PATH`, `pcap:PATH` or `udp://GROUP:PORT[?iface=ADDR]`.
    pub fn parse(text: &str) -> Result<Self, SourceError> {
        let bad = |reason: &str| SourceError::BadSpec {
            spec: text.to_string(),
            reason: reason.to_string(),
        };
        if let Some(path) = text.strip_prefix("file:") {
            if path.is_empty() {
                return Err(bad("no path after file:"));
            }
            return Ok(SourceSpec::File(PathBuf::from(path)));
        }
        if let Some(path) = text.strip_prefix("pcap:") {
            if path.is_empty() {
                return Err(bad("no path after pcap:"));
            }
            return Ok(SourceSpec::Pcap(PathBuf::from(path)));
        }
        if text.starts_with("udp://") {
            return UdpSpec::parse(text).map(SourceSpec::Udp);
        }
        Err(bad("must start with file:, pcap: or udp://"))
    }

    /// Whether the source is a recording (it ends) rather than a live feed.
    pub fn is_recorded(&self) -> bool {
        !matches!(self, SourceSpec::Udp(_))
    }
}

impl fmt::Display for SourceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SourceSpec::File(p) => write!(f, "file:{}", p.display()),
            SourceSpec::Pcap(p) => write!(f, "pcap:{}", p.display()),
            SourceSpec::Udp(u) => u.fmt(f),
        }
    }
}

impl std::str::FromStr for SourceSpec {
    type Err = SourceError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SourceSpec::parse(s)
    }
}
