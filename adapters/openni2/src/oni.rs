//! A repair for `.oni` recordings whose stream did not answer OpenNI2's
//! cropping property (the runtime's Dummy device, some third-party
//! drivers): OpenNI2's recorder then leaves out the `xnCropping` record,
//! and OpenNI2's player delivers no frame at all from the file, because
//! its stream asks for that property before every frame.
//!
//! [`add_missing_cropping`] writes the record (cropping off) in the place
//! of the recorder's `xnIsGenerating` record, which only OpenNI 1.x
//! playback reads and which has exactly the same size, so no offset in
//! the file moves. File layout (OpenNI2 `Source/Drivers/OniFile`): a
//! 24-byte header, then records of a 28-byte header (magic `NIR\0`, type,
//! node id, fields size, payload size, u32 each, and a u64 undo position),
//! fields, payload; a property's fields are its name (u32 length with the
//! NUL, bytes) and its value; an end record closes the file.

use std::path::{Path, PathBuf};

const RECORD_MAGIC: u32 = 0x0052_494e;
const GENERAL_PROPERTY: u32 = 0x06;
const INT_PROPERTY: u32 = 0x03;
const END: u32 = 0x0b;
const HEADER_LEN: usize = 28;
const FILE_HEADER_LEN: usize = 24;
/// Fields size of both records: header + name + value.
const RECORD_LEN: usize = HEADER_LEN + 4 + 15 + 4 + 8;

/// Why a recording could not be repaired; displays as `<path>: <what>`.
#[derive(Debug)]
pub struct OniRepairError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub kind: OniRepairKind,
}

/// What is wrong with a recording [`add_missing_cropping`] refuses.
#[derive(Debug)]
#[non_exhaustive]
pub enum OniRepairKind {
    /// The file cannot be read.
    Read(std::io::Error),
    /// It does not start with `NI10`.
    NotOni,
    /// A record's header is not one (bad magic, or shorter than a header),
    /// at this byte.
    Damaged(usize),
    /// No `xnIsGenerating` record, whose place the cropping record takes.
    NoSlot,
    /// The `xnIsGenerating` record is cut short.
    Truncated,
    /// The repaired file cannot be written.
    Write(std::io::Error),
}

impl std::fmt::Display for OniRepairError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.kind)
    }
}

impl std::fmt::Display for OniRepairKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Read(e) | Self::Write(e) => write!(f, "{e}"),
            Self::NotOni => f.write_str("not an OpenNI2 recording (no NI10 header)"),
            Self::Damaged(at) => write!(f, "damaged record at byte {at}"),
            Self::NoSlot => f.write_str(
                "no xnIsGenerating record to put the cropping record in (not made by OpenNI2's recorder?)",
            ),
            Self::Truncated => f.write_str("truncated record"),
        }
    }
}

impl std::error::Error for OniRepairError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.kind {
            OniRepairKind::Read(e) | OniRepairKind::Write(e) => Some(e),
            _ => None,
        }
    }
}

/// What [`add_missing_cropping`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Repair {
    /// The record was written.
    Added,
    /// The recording has its cropping record already; nothing was changed.
    AlreadyPlayable,
}

fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(b.try_into().ok()?))
}

/// A record's name, for property records.
fn property_name(bytes: &[u8], at: usize) -> Option<&[u8]> {
    let len = usize::try_from(u32_at(bytes, at + HEADER_LEN)?).ok()?;
    let start = at + HEADER_LEN + 4;
    bytes.get(start..start + len.checked_sub(1)?)
}

/// Adds the cropping record (disabled, full `width` x `height`) to the
/// recording at `path`, in place.
pub fn add_missing_cropping(
    path: &Path,
    width: u16,
    height: u16,
) -> Result<Repair, OniRepairError> {
    let fail = |kind| OniRepairError {
        path: path.to_owned(),
        kind,
    };
    let mut bytes = std::fs::read(path).map_err(|e| fail(OniRepairKind::Read(e)))?;
    if bytes.get(..4) != Some(b"NI10") {
        return Err(fail(OniRepairKind::NotOni));
    }
    let mut at = FILE_HEADER_LEN;
    let mut slot = None;
    while let Some(magic) = u32_at(&bytes, at) {
        if magic != RECORD_MAGIC {
            return Err(fail(OniRepairKind::Damaged(at)));
        }
        let kind = u32_at(&bytes, at + 4).unwrap_or(0);
        if kind == END {
            // The recorder may leave bytes of an undone record after its end.
            break;
        }
        let fields = u32_at(&bytes, at + 12).unwrap_or(0) as usize;
        let payload = u32_at(&bytes, at + 16).unwrap_or(0) as usize;
        if fields < HEADER_LEN {
            return Err(fail(OniRepairKind::Damaged(at)));
        }
        let name = property_name(&bytes, at);
        if kind == GENERAL_PROPERTY && name == Some(b"xnCropping") {
            return Ok(Repair::AlreadyPlayable);
        }
        if kind == INT_PROPERTY && name == Some(b"xnIsGenerating") && fields == RECORD_LEN {
            slot = Some((at, u32_at(&bytes, at + 8).unwrap_or(1)));
        }
        at = at.saturating_add(fields).saturating_add(payload);
    }
    let (at, node) = slot.ok_or_else(|| fail(OniRepairKind::NoSlot))?;
    let mut record = Vec::with_capacity(RECORD_LEN);
    for v in [RECORD_MAGIC, GENERAL_PROPERTY, node, RECORD_LEN as u32, 0] {
        record.extend_from_slice(&v.to_le_bytes());
    }
    record.extend_from_slice(&0u64.to_le_bytes());
    record.extend_from_slice(&11u32.to_le_bytes());
    record.extend_from_slice(b"xnCropping\0");
    // XnCropping: enabled (XnBool, 4 bytes), x, y offsets, width, height (u16).
    record.extend_from_slice(&12u32.to_le_bytes());
    record.extend_from_slice(&0i32.to_le_bytes());
    for v in [0u16, 0, width, height] {
        record.extend_from_slice(&v.to_le_bytes());
    }
    let target = bytes
        .get_mut(at..at + RECORD_LEN)
        .ok_or_else(|| fail(OniRepairKind::Truncated))?;
    target.copy_from_slice(&record);
    std::fs::write(path, bytes).map_err(|e| fail(OniRepairKind::Write(e)))?;
    Ok(Repair::Added)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn files_that_are_not_recordings_are_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("omnisurf-oni-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("not.oni");
        std::fs::write(&path, b"hello").unwrap();
        let err = add_missing_cropping(&path, 320, 240).unwrap_err();
        assert!(
            err.to_string().contains("not.oni") && err.kind.to_string().contains("NI10"),
            "{err}"
        );
        let mut header_only = b"NI10".to_vec();
        header_only.resize(FILE_HEADER_LEN, 0);
        std::fs::write(&path, &header_only).unwrap();
        let err = add_missing_cropping(&path, 320, 240).unwrap_err();
        assert!(matches!(err.kind, OniRepairKind::NoSlot), "{err}");
        assert!(err.to_string().contains("xnIsGenerating"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
