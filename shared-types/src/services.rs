//! iceoryx2 service names. Every run lives under its own `--domain` so two runs on one host never
//! see each other's samples: `quadfdi/<domain>/<stream>`.

/// Default domain when `--domain` is not given.
pub const DEFAULT_DOMAIN: &str = "default";

/// The streams of docs/ARCHITECTURE.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// SensorSample, plant → all.
    Sensor,
    /// CommandSample, controller → plant, FDI, monitor.
    Command,
    /// HealthSample, FDI → controller, monitor.
    Health,
    /// TruthSample, plant → monitor.
    Truth,
}

impl Stream {
    /// Every stream, in [`Stream::index`] order.
    pub const ALL: [Stream; 4] = [Self::Sensor, Self::Command, Self::Health, Self::Truth];

    /// Position in [`Stream::ALL`], for per-stream tables.
    pub const fn index(self) -> usize {
        match self {
            Self::Sensor => 0,
            Self::Command => 1,
            Self::Health => 2,
            Self::Truth => 3,
        }
    }

    /// Last path element of the service name.
    pub fn leaf(self) -> &'static str {
        match self {
            Self::Sensor => "sensor",
            Self::Command => "command",
            Self::Health => "health",
            Self::Truth => "truth",
        }
    }
}

/// One value per stream, indexed by [`Stream`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PerStream<T>(pub [T; 4]);

impl<T> core::ops::Index<Stream> for PerStream<T> {
    type Output = T;
    fn index(&self, s: Stream) -> &T {
        &self.0[s.index()]
    }
}

impl<T> core::ops::IndexMut<Stream> for PerStream<T> {
    fn index_mut(&mut self, s: Stream) -> &mut T {
        &mut self.0[s.index()]
    }
}

/// Full service name of `stream` in `domain`.
pub fn service_name(domain: &str, stream: Stream) -> String {
    format!("quadfdi/{domain}/{}", stream.leaf())
}

/// Check a domain name: 1–64 characters of `[A-Za-z0-9_-]`, so it is a single path element.
pub fn validate_domain(domain: &str) -> Result<(), String> {
    if domain.is_empty() || domain.len() > 64 {
        return Err(format!("--domain '{domain}': must be 1 to 64 characters"));
    }
    if let Some(c) = domain
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
    {
        return Err(format!(
            "--domain '{domain}': character '{c}' is not allowed (use A-Z a-z 0-9 - _)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn names_are_under_the_domain() {
        assert_eq!(service_name("run7", Stream::Health), "quadfdi/run7/health");
        assert!(validate_domain("a/b").is_err());
        assert!(validate_domain("").is_err());
        assert!(validate_domain("ci-run_3").is_ok());
    }
}
