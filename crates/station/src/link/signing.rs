//! MAVLink 2 signing key (loaded from a file; never printed).

use std::path::Path;

/// A 32-byte MAVLink 2 signing secret. `Debug` never shows the key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(<redacted>)")
    }
}

/// Why a key file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum SigningKeyError {
    /// (The OS error in the message only, so a printed chain shows it once.)
    #[error("cannot read signing key file {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("signing key file {path}: expected 32 raw bytes or 64 hex digits, found {len} bytes")]
    Format { path: String, len: usize },
}

impl SigningKey {
    pub fn from_bytes(b: [u8; 32]) -> Self {
        Self(b)
    }

    pub fn bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// Parse a key file's contents: exactly 32 raw bytes, or 64 hex digits
    /// (surrounding whitespace allowed).
    pub fn parse(contents: &[u8]) -> Option<Self> {
        if let Ok(raw) = <[u8; 32]>::try_from(contents) {
            // A 32-byte file of hex digits would be a 16-byte key: not accepted.
            if !raw.iter().all(u8::is_ascii_hexdigit) {
                return Some(Self(raw));
            }
        }
        let text = std::str::from_utf8(contents).ok()?.trim();
        if text.len() != 64 {
            return None;
        }
        let mut key = [0u8; 32];
        for (i, out) in key.iter_mut().enumerate() {
            *out = u8::from_str_radix(text.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(Self(key))
    }

    /// Load a key file.
    pub fn from_file(path: &Path) -> Result<Self, SigningKeyError> {
        let shown = path.display().to_string();
        let contents = std::fs::read(path).map_err(|error| SigningKeyError::Io {
            path: shown.clone(),
            error,
        })?;
        Self::parse(&contents).ok_or(SigningKeyError::Format {
            path: shown,
            len: contents.len(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_hex_and_raw_and_hides_key() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n";
        let k = SigningKey::parse(hex.as_bytes()).expect("hex");
        assert_eq!(k.bytes()[1], 0x11);
        assert_eq!(format!("{k:?}"), "SigningKey(<redacted>)");
        let raw = [0xA5u8; 32];
        assert_eq!(SigningKey::parse(&raw).expect("raw").bytes(), &raw);
        assert!(SigningKey::parse(b"short").is_none());
        assert!(SigningKey::parse(&[b'a'; 32]).is_none());
    }
}
