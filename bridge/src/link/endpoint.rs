//! Link endpoints, chosen by URL scheme:
//!
//! * `tcpout://host:port`: TCP client; reconnects with exponential back-off.
//! * `tcpin://host:port`: TCP server; any number of clients at once.
//! * `udpin://host:port`: bind here; replies go to every peer heard from.
//! * `udpout://host:port`: send there (from an ephemeral port); reads the replies.
//! * `serial:///dev/ttyUSB0:57600`: a serial port and its baud rate.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// A parsed endpoint URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    TcpOut { host: String, port: u16 },
    TcpIn { host: String, port: u16 },
    UdpIn { host: String, port: u16 },
    UdpOut { host: String, port: u16 },
    Serial { path: String, baud: u32 },
}

/// Why a URL is not an endpoint.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EndpointError {
    #[error("`{0}`: missing scheme (tcpout://, tcpin://, udpin://, udpout://, serial://)")]
    NoScheme(String),
    #[error("`{url}`: unknown scheme `{scheme}`")]
    UnknownScheme { url: String, scheme: String },
    #[error("`{0}`: expected host:port")]
    NoPort(String),
    #[error("`{0}`: bad port")]
    BadPort(String),
    #[error("`{0}`: empty host")]
    EmptyHost(String),
    #[error("`{0}`: expected serial:///path/to/device:baud")]
    BadSerial(String),
}

fn host_port(url: &str, rest: &str) -> Result<(String, u16), EndpointError> {
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| EndpointError::NoPort(url.to_string()))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(EndpointError::EmptyHost(url.to_string()));
    }
    let port = port
        .parse::<u16>()
        .map_err(|_| EndpointError::BadPort(url.to_string()))?;
    Ok((host.to_string(), port))
}

impl FromStr for Endpoint {
    type Err = EndpointError;

    fn from_str(url: &str) -> Result<Self, Self::Err> {
        let url = url.trim();
        let (scheme, rest) = url
            .split_once("://")
            .ok_or_else(|| EndpointError::NoScheme(url.to_string()))?;
        match scheme.to_ascii_lowercase().as_str() {
            "tcpout" | "tcp" => {
                host_port(url, rest).map(|(host, port)| Endpoint::TcpOut { host, port })
            }
            "tcpin" => host_port(url, rest).map(|(host, port)| Endpoint::TcpIn { host, port }),
            "udpin" | "udp" => {
                host_port(url, rest).map(|(host, port)| Endpoint::UdpIn { host, port })
            }
            "udpout" => host_port(url, rest).map(|(host, port)| Endpoint::UdpOut { host, port }),
            "serial" => {
                let (path, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| EndpointError::BadSerial(url.to_string()))?;
                let baud = baud
                    .parse::<u32>()
                    .ok()
                    .filter(|b| *b > 0)
                    .ok_or_else(|| EndpointError::BadSerial(url.to_string()))?;
                if path.is_empty() {
                    return Err(EndpointError::BadSerial(url.to_string()));
                }
                Ok(Endpoint::Serial {
                    path: path.to_string(),
                    baud,
                })
            }
            other => Err(EndpointError::UnknownScheme {
                url: url.to_string(),
                scheme: other.to_string(),
            }),
        }
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let hp = |f: &mut fmt::Formatter<'_>, s: &str, h: &str, p: &u16| {
            if h.contains(':') {
                write!(f, "{s}://[{h}]:{p}")
            } else {
                write!(f, "{s}://{h}:{p}")
            }
        };
        match self {
            Endpoint::TcpOut { host, port } => hp(f, "tcpout", host, port),
            Endpoint::TcpIn { host, port } => hp(f, "tcpin", host, port),
            Endpoint::UdpIn { host, port } => hp(f, "udpin", host, port),
            Endpoint::UdpOut { host, port } => hp(f, "udpout", host, port),
            Endpoint::Serial { path, baud } => write!(f, "serial://{path}:{baud}"),
        }
    }
}

impl Endpoint {
    /// `host:port` of a network endpoint.
    pub fn address(&self) -> Option<String> {
        match self {
            Endpoint::TcpOut { host, port }
            | Endpoint::TcpIn { host, port }
            | Endpoint::UdpIn { host, port }
            | Endpoint::UdpOut { host, port } => Some(if host.contains(':') {
                format!("[{host}]:{port}")
            } else {
                format!("{host}:{port}")
            }),
            Endpoint::Serial { .. } => None,
        }
    }
}

impl Serialize for Endpoint {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_string())
    }
}

impl<'de> Deserialize<'de> for Endpoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_scheme() {
        assert_eq!(
            "tcpout://127.0.0.1:5760".parse::<Endpoint>().unwrap(),
            Endpoint::TcpOut {
                host: "127.0.0.1".into(),
                port: 5760
            }
        );
        assert_eq!(
            "tcpin://0.0.0.0:5790".parse::<Endpoint>().unwrap(),
            Endpoint::TcpIn {
                host: "0.0.0.0".into(),
                port: 5790
            }
        );
        assert_eq!(
            "udpin://0.0.0.0:14550".parse::<Endpoint>().unwrap(),
            Endpoint::UdpIn {
                host: "0.0.0.0".into(),
                port: 14550
            }
        );
        assert_eq!(
            "UDPOUT://localhost:14551".parse::<Endpoint>().unwrap(),
            Endpoint::UdpOut {
                host: "localhost".into(),
                port: 14551
            }
        );
        assert_eq!(
            "serial:///dev/ttyUSB0:57600".parse::<Endpoint>().unwrap(),
            Endpoint::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 57600
            }
        );
        assert_eq!(
            "tcpout://[::1]:5760".parse::<Endpoint>().unwrap().address(),
            Some("[::1]:5760".into())
        );
    }

    #[test]
    fn rejects_bad_urls() {
        assert!(matches!(
            "127.0.0.1:5760".parse::<Endpoint>(),
            Err(EndpointError::NoScheme(_))
        ));
        assert!(matches!(
            "http://a:1".parse::<Endpoint>(),
            Err(EndpointError::UnknownScheme { .. })
        ));
        assert!(matches!(
            "tcpout://host".parse::<Endpoint>(),
            Err(EndpointError::NoPort(_))
        ));
        assert!(matches!(
            "tcpout://host:99999".parse::<Endpoint>(),
            Err(EndpointError::BadPort(_))
        ));
        assert!(matches!(
            "udpin://:14550".parse::<Endpoint>(),
            Err(EndpointError::EmptyHost(_))
        ));
        assert!(matches!(
            "serial:///dev/ttyUSB0".parse::<Endpoint>(),
            Err(EndpointError::BadSerial(_))
        ));
        assert!(matches!(
            "serial:///dev/ttyUSB0:0".parse::<Endpoint>(),
            Err(EndpointError::BadSerial(_))
        ));
    }

    #[test]
    fn display_round_trips() {
        for url in [
            "tcpout://127.0.0.1:5760",
            "tcpin://0.0.0.0:1",
            "udpin://0.0.0.0:14550",
            "udpout://10.0.0.2:14550",
            "serial:///dev/ttyACM0:115200",
            "tcpout://[::1]:5760",
        ] {
            let e: Endpoint = url.parse().unwrap();
            assert_eq!(e.to_string(), url);
        }
    }
}
