//! iceoryx2 service names. Every run lives under its own `--domain` so two runs on one host never
//! see each other's samples: `quadfdi/<domain>/<stream>`.

/// Default domain when `--domain` is not given.
pub const DEFAULT_DOMAIN: &str = "default";

/// The streams of DESIGN.md §1.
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
