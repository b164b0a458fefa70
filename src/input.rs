//! Reading the files a scene names: regular files only (a device such as `/dev/zero` would
//! be read until memory runs out, a FIFO would block the load forever), each at most
//! [`max_file_size`] bytes, with messages that name the file and the limit.

use anyhow::{bail, Context, Result};
use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// The default largest input file: 16 GiB, above any mesh or texture a scene of this renderer
/// holds in memory (and a bound that a device or a runaway file reaches quickly).
pub const DEFAULT_MAX_FILE_SIZE: u64 = 16 << 30;

static MAX_FILE_SIZE: AtomicU64 = AtomicU64::new(DEFAULT_MAX_FILE_SIZE);

/// The largest input file read (`--max-file-size`).
pub fn max_file_size() -> u64 {
    MAX_FILE_SIZE.load(Ordering::Relaxed)
}

/// Sets the largest input file read, for the whole process (`--max-file-size`).
pub fn set_max_file_size(bytes: u64) {
    MAX_FILE_SIZE.store(bytes, Ordering::Relaxed);
}

/// Checks that `path` is a regular file (after symlinks) no larger than [`max_file_size`],
/// without opening it (opening a FIFO blocks); returns its size.
pub fn check_input(path: &Path) -> Result<u64> {
    let label = path.display();
    let meta = std::fs::metadata(path).with_context(|| format!("{label}: cannot read"))?;
    if !meta.is_file() {
        let kind = if meta.is_dir() {
            "a directory"
        } else {
            use std::os::unix::fs::FileTypeExt;
            let t = meta.file_type();
            if t.is_fifo() {
                "a FIFO"
            } else if t.is_char_device() || t.is_block_device() {
                "a device"
            } else if t.is_socket() {
                "a socket"
            } else {
                "not a regular file"
            }
        };
        bail!(
            "{label}: {kind}, not a regular file: wisp reads scene inputs from regular files only"
        );
    }
    let limit = max_file_size();
    if meta.len() > limit {
        bail!(
            "{label}: {} bytes, above the limit of {limit} bytes per input file \
             (--max-file-size raises it)",
            meta.len()
        );
    }
    Ok(meta.len())
}

/// The bytes of the input file `path` ([`check_input`]); a file that grows past the limit
/// while it is read is refused too.
pub fn read(path: &Path) -> Result<Vec<u8>> {
    let len = check_input(path)?;
    let limit = max_file_size();
    let label = path.display();
    let file = std::fs::File::open(path).with_context(|| format!("{label}: cannot read"))?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .with_context(|| format!("{label}: cannot read"))?;
    if bytes.len() as u64 > limit {
        bail!(
            "{label}: grew past the limit of {limit} bytes per input file while it was read \
             (--max-file-size raises it)"
        );
    }
    Ok(bytes)
}

/// The text of the input file `path` ([`read`]), which must be UTF-8.
pub fn read_to_string(path: &Path) -> Result<String> {
    let bytes = read(path)?;
    String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{}: cannot read: not UTF-8 text (at byte {})",
            path.display(),
            e.utf8_error().valid_up_to()
        )
    })
}
