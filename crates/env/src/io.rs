//! Atomic writes: a reader never sees a half-written file, and a failed write leaves the old
//! file in place; gzip for large data files (`*.gz` is read decompressed by `read_file`).

use crate::error::{EnvError, Result};
use std::io::{Read, Write};
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path`, syncs it, then renames it over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| EnvError::io(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(EnvError::io(path, e));
    }
    Ok(())
}

/// `bytes` gzip-compressed.
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).expect("writing to memory");
    e.finish().expect("writing to memory")
}

/// The content of gzip `bytes`.
pub fn gunzip(bytes: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut out = Vec::new();
    flate2::read::GzDecoder::new(bytes).read_to_end(&mut out)?;
    Ok(out)
}

/// [`write_atomic`], compressed when `path` ends in `.gz`.
pub fn write_data(path: &Path, bytes: &[u8]) -> Result<()> {
    if path.extension().is_some_and(|e| e == "gz") {
        write_atomic(path, &gzip(bytes))
    } else {
        write_atomic(path, bytes)
    }
}

#[cfg(test)]
mod gzip_tests {
    use super::*;

    #[test]
    fn gz_files_are_written_compressed_and_read_back_plain() {
        let dir = tempfile::tempdir().unwrap();
        let text = b"[{\"a\": 1}]".repeat(100);
        let gz = dir.path().join("x.json.gz");
        write_data(&gz, &text).unwrap();
        let raw = std::fs::read(&gz).unwrap();
        assert!(raw.len() < text.len() / 4 && raw[..2] == [0x1f, 0x8b]);
        assert_eq!(crate::error::read_file(&gz).unwrap(), text);
        let plain = dir.path().join("x.json");
        write_data(&plain, &text).unwrap();
        assert_eq!(std::fs::read(&plain).unwrap(), text);
        std::fs::write(&gz, b"not gzip").unwrap();
        let e = crate::error::read_file(&gz).unwrap_err().to_string();
        assert!(e.contains("x.json.gz") && e.contains("not gzip"), "{e}");
    }

    #[test]
    fn a_file_is_read_plain_else_gzipped_beside_it() {
        use crate::error::read_file_or_gz;
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("metrics.jsonl");
        let e = read_file_or_gz(&log).unwrap_err().to_string();
        assert!(e.contains("metrics.jsonl"), "{e}");
        write_data(&dir.path().join("metrics.jsonl.gz"), b"packed").unwrap();
        assert_eq!(read_file_or_gz(&log).unwrap(), b"packed");
        std::fs::write(&log, b"plain").unwrap();
        assert_eq!(
            read_file_or_gz(&log).unwrap(),
            b"plain",
            "the plain file first"
        );
    }
}
