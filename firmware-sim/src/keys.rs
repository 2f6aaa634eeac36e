//! Ed25519 key files for signed deploys, MCUboot-style: `tessera-sim keygen --out DIR`
//! writes a key pair, `tessera-train export --signing-key DIR/signing.key` signs an
//! image, and `tessera-sim deploy|run --public-key DIR/public.key` provisions the
//! simulated device with the public half.
//!
//! File format (both files): one line of 64 hexadecimal digits, the 32 key bytes in
//! order, then a newline; reading accepts either case and surrounding whitespace.
//! `signing.key` holds the Ed25519 secret seed (RFC 8032 §5.1.5, what
//! `SigningKey::from_bytes` takes), created with mode 0600 on Unix; `public.key` holds
//! the compressed public point (`VerifyingKey::to_bytes`).

use std::io::{Read as _, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rand::TryRng as _;
use tessera_shared::image::{SigningKey, VerifyingKey};

/// File name of the secret half in a `keygen` folder.
pub const SIGNING_KEY_FILE: &str = "signing.key";
/// File name of the public half in a `keygen` folder.
pub const PUBLIC_KEY_FILE: &str = "public.key";

/// The two files [`generate_key_pair`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KeyPairFiles {
    /// `DIR/signing.key`: the secret seed, for `tessera-train export --signing-key`.
    pub signing: PathBuf,
    /// `DIR/public.key`: the public key, for `tessera-sim deploy|run --public-key`.
    pub public: PathBuf,
}

/// Generates a key pair from the operating system's random generator and writes it
/// into `dir` (created when missing). Refuses, writing nothing, when either file
/// already exists.
pub fn generate_key_pair(dir: &Path) -> anyhow::Result<KeyPairFiles> {
    let mut seed = [0u8; 32];
    rand::rngs::SysRng
        .try_fill_bytes(&mut seed)
        .map_err(|e| anyhow::anyhow!("the operating system's random generator failed: {e}"))?;
    write_key_pair(dir, &SigningKey::from_bytes(&seed))
}

/// Writes `key` as `dir/signing.key` and its public half as `dir/public.key` (see the
/// module doc). Refuses, writing nothing, when either file already exists.
pub fn write_key_pair(dir: &Path, key: &SigningKey) -> anyhow::Result<KeyPairFiles> {
    let files =
        KeyPairFiles { signing: dir.join(SIGNING_KEY_FILE), public: dir.join(PUBLIC_KEY_FILE) };
    for f in [&files.signing, &files.public] {
        if f.exists() {
            bail!(
                "{} already exists: refusing to overwrite a key (choose another --out)",
                f.display()
            );
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_new(&files.signing, &hex_line(&key.to_bytes()), true)?;
    write_new(&files.public, &hex_line(&key.verifying_key().to_bytes()), false)?;
    Ok(files)
}

/// Creates `path` (failing if it exists) with `text`; `secret` files get mode 0600.
fn write_new(path: &Path, text: &str, secret: bool) -> anyhow::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.mode(if secret { 0o600 } else { 0o644 });
    }
    #[cfg(not(unix))]
    let _ = secret;
    let mut file =
        options.open(path).with_context(|| format!("cannot create {}", path.display()))?;
    file.write_all(text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}

fn hex_line(bytes: &[u8; 32]) -> String {
    let mut s: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    s.push('\n');
    s
}

/// Reads 32 key bytes written as 64 hex digits (see the module doc).
fn read_key_bytes(path: &Path, what: &str) -> anyhow::Result<[u8; 32]> {
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    let mut text = String::new();
    file.take(4096)
        .read_to_string(&mut text)
        .with_context(|| format!("{what} {} is not a text key file", path.display()))?;
    let hex = text.trim();
    let digits: Option<Vec<u8>> = hex.chars().map(|c| c.to_digit(16).map(|d| d as u8)).collect();
    match digits {
        Some(d) if d.len() == 64 => {
            let mut out = [0u8; 32];
            for (o, pair) in out.iter_mut().zip(d.chunks_exact(2)) {
                *o = pair[0] << 4 | pair[1];
            }
            Ok(out)
        }
        _ => bail!(
            "{what} {} is not 64 hexadecimal digits (32 key bytes; `tessera-sim keygen` writes \
             this format)",
            path.display()
        ),
    }
}

/// Reads a signing (secret) key file written by [`write_key_pair`].
pub fn read_signing_key(path: &Path) -> anyhow::Result<SigningKey> {
    Ok(SigningKey::from_bytes(&read_key_bytes(path, "signing key")?))
}

/// Reads a public key file written by [`write_key_pair`]; refuses bytes that are not a
/// point of the curve, and weak (small-order) points, under which signatures mean
/// nothing.
pub fn read_public_key(path: &Path) -> anyhow::Result<VerifyingKey> {
    let bytes = read_key_bytes(path, "public key")?;
    let key = VerifyingKey::from_bytes(&bytes).map_err(|_| {
        anyhow::anyhow!("public key {} is not an Ed25519 public key", path.display())
    })?;
    if key.is_weak() {
        bail!("public key {} is a weak (small-order) Ed25519 point", path.display());
    }
    Ok(key)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tessera-keys-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn key_files_round_trip_as_documented() {
        let dir = scratch("round-trip");
        let key = SigningKey::from_bytes(&[0xA5; 32]);
        let files = write_key_pair(&dir, &key).unwrap();
        let text = std::fs::read_to_string(&files.signing).unwrap();
        assert_eq!(text, format!("{}\n", "a5".repeat(32)));
        assert_eq!(read_signing_key(&files.signing).unwrap().to_bytes(), key.to_bytes());
        assert_eq!(read_public_key(&files.public).unwrap(), key.verifying_key());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = std::fs::metadata(&files.signing).unwrap().permissions().mode();
            assert_eq!(mode & 0o077, 0, "signing.key is readable by others: {mode:o}");
        }
        // Upper case and surrounding whitespace read the same.
        let upper = dir.join("upper.key");
        std::fs::write(&upper, format!("  {}\r\n", "A5".repeat(32))).unwrap();
        assert_eq!(read_signing_key(&upper).unwrap().to_bytes(), key.to_bytes());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn keygen_refuses_to_overwrite_and_generates_distinct_keys() {
        let dir = scratch("overwrite");
        let first = generate_key_pair(&dir).unwrap();
        let before = std::fs::read(&first.signing).unwrap();
        let e = generate_key_pair(&dir).unwrap_err().to_string();
        assert!(e.contains("signing.key") && e.contains("refusing to overwrite"), "{e}");
        assert_eq!(std::fs::read(&first.signing).unwrap(), before);
        // Only the public half present: still refused, and signing.key is not created.
        std::fs::remove_file(&first.signing).unwrap();
        let e = generate_key_pair(&dir).unwrap_err().to_string();
        assert!(e.contains("public.key"), "{e}");
        assert!(!first.signing.exists());
        let other = generate_key_pair(&dir.join("b")).unwrap();
        assert_ne!(std::fs::read(&other.signing).unwrap(), before);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn malformed_key_files_are_refused_with_the_path() {
        let dir = scratch("malformed");
        std::fs::create_dir_all(&dir).unwrap();
        for (name, body) in [
            ("short.key", "abcd\n".to_string()),
            ("nothex.key", "zz".repeat(32)),
            ("raw.key", String::from_utf8_lossy(&[7u8; 32]).into_owned()),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, body).unwrap();
            let e = read_public_key(&p).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("64 hexadecimal digits"), "{e}");
        }
        // The identity point (small order) is refused as a public key.
        let weak = dir.join("weak.key");
        let mut identity = [0u8; 32];
        identity[0] = 1;
        std::fs::write(&weak, hex_line(&identity)).unwrap();
        let e = read_public_key(&weak).unwrap_err().to_string();
        assert!(e.contains("weak.key") && e.contains("weak"), "{e}");
        let e = read_public_key(&dir.join("missing.key")).unwrap_err().to_string();
        assert!(e.contains("missing.key"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
