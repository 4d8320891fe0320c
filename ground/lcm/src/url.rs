//! LCM provider URLs: `udpm://ADDR:PORT?ttl=N&recv_buf_size=N` and `memq://`, with
//! `LCM_DEFAULT_URL` and LCM's default `udpm://239.255.76.67:7667?ttl=0`.

use std::net::Ipv4Addr;

/// LCM's default URL, used when none is given and `LCM_DEFAULT_URL` is unset or empty.
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// The environment variable naming the default URL.
pub const DEFAULT_URL_ENV: &str = "LCM_DEFAULT_URL";

/// A parsed provider URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Url {
    /// UDP multicast.
    Udpm(UdpmParams),
    /// In-process queue; `capacity` bounds the queue (`?capacity=N`, default 1024).
    Memq {
        /// Queue capacity in messages.
        capacity: usize,
    },
}

/// Parameters of a `udpm://` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UdpmParams {
    /// Multicast group.
    pub addr: Ipv4Addr,
    /// UDP port.
    pub port: u16,
    /// Multicast TTL; 0 keeps packets on this host.
    pub ttl: u8,
    /// Requested kernel receive buffer (SO_RCVBUF) in bytes; 0 keeps the default.
    pub recv_buf_size: usize,
}

/// A URL that cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("bad LCM URL {url:?}: {why}")]
pub struct UrlError {
    /// The URL.
    pub url: String,
    /// What is wrong.
    pub why: String,
}

impl Url {
    /// The URL to use when none is given: `LCM_DEFAULT_URL` if set and non-empty, else
    /// [`DEFAULT_URL`].
    pub fn default_url() -> String {
        match std::env::var(DEFAULT_URL_ENV) {
            Ok(s) if !s.is_empty() => s,
            _ => DEFAULT_URL.to_string(),
        }
    }

    /// Parses `s`; an empty string means [`Url::default_url`].
    pub fn parse(s: &str) -> Result<Url, UrlError> {
        let owned;
        let s = if s.is_empty() {
            owned = Url::default_url();
            owned.as_str()
        } else {
            s
        };
        let err = |why: &str| UrlError {
            url: s.to_string(),
            why: why.to_string(),
        };
        let (provider, rest) = s
            .split_once("://")
            .ok_or_else(|| err("expected PROVIDER://"))?;
        let (network, query) = match rest.split_once('?') {
            Some((n, q)) => (n, q),
            None => (rest, ""),
        };
        let mut args = Vec::new();
        for kv in query.split('&').filter(|kv| !kv.is_empty()) {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| err("option without '='"))?;
            args.push((k, v));
        }
        match provider {
            "udpm" => {
                let mut p = UdpmParams {
                    addr: Ipv4Addr::new(239, 255, 76, 67),
                    port: 7667,
                    ttl: 0,
                    recv_buf_size: 0,
                };
                if !network.is_empty() {
                    let (a, port) = match network.rsplit_once(':') {
                        Some((a, port)) => (a, Some(port)),
                        None => (network, None),
                    };
                    p.addr = a.parse().map_err(|_| err("bad multicast address"))?;
                    if let Some(port) = port {
                        p.port = port.parse().map_err(|_| err("bad port"))?;
                    }
                }
                if !p.addr.is_multicast() {
                    return Err(err("address is not multicast (224.0.0.0/4)"));
                }
                for (k, v) in args {
                    match k {
                        "ttl" => p.ttl = v.parse().map_err(|_| err("bad ttl (0..=255)"))?,
                        "recv_buf_size" => {
                            p.recv_buf_size = v.parse().map_err(|_| err("bad recv_buf_size"))?
                        }
                        _ => return Err(err(&format!("unknown udpm option {k}"))),
                    }
                }
                Ok(Url::Udpm(p))
            }
            "memq" => {
                let mut capacity = 1024;
                for (k, v) in args {
                    match k {
                        "capacity" => {
                            capacity = v.parse().map_err(|_| err("bad capacity"))?;
                            if capacity == 0 {
                                return Err(err("capacity must be at least 1"));
                            }
                        }
                        _ => return Err(err(&format!("unknown memq option {k}"))),
                    }
                }
                Ok(Url::Memq { capacity })
            }
            _ => Err(err("unknown provider (udpm, memq)")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_udpm_forms() {
        let u = Url::parse("udpm://239.1.2.3:7700?ttl=1&recv_buf_size=2097152").unwrap();
        assert_eq!(
            u,
            Url::Udpm(UdpmParams {
                addr: Ipv4Addr::new(239, 1, 2, 3),
                port: 7700,
                ttl: 1,
                recv_buf_size: 2_097_152
            })
        );
        let u = Url::parse("udpm://").unwrap();
        assert_eq!(
            u,
            Url::Udpm(UdpmParams {
                addr: Ipv4Addr::new(239, 255, 76, 67),
                port: 7667,
                ttl: 0,
                recv_buf_size: 0
            })
        );
        assert_eq!(Url::parse("memq://").unwrap(), Url::Memq { capacity: 1024 });
        assert_eq!(
            Url::parse("memq://?capacity=4").unwrap(),
            Url::Memq { capacity: 4 }
        );
    }

    #[test]
    fn rejects_bad_urls() {
        for bad in [
            "udpm://10.0.0.1:7667",
            "udpm://239.0.0.1:99999",
            "udpm://239.0.0.1:7667?ttl=300",
            "udpm://239.0.0.1:7667?foo=1",
            "udpm://239.0.0.1:7667?ttl",
            "tcpq://x",
            "nonsense",
            "memq://?capacity=0",
        ] {
            assert!(Url::parse(bad).is_err(), "{bad}");
        }
    }
}
