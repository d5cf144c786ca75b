//! Bounds of MCAP record bodies, checked before the `mcap` crate parses them: every
//! length-prefixed field (string, byte array, map, array) must lie inside its record's body.
//! The crate allocates a string or byte field by its declared length before reading it, so a
//! 30-byte record claiming a 4 GiB string would otherwise allocate 4 GiB.

use mcap::records::op;

use crate::reader::ReadError;

/// A length-prefixed field that runs past its record's body.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "record 0x{opcode:02x}: a field of {length} bytes at offset {at} runs past the {body}-byte body"
)]
pub struct FieldOutOfBounds {
    pub opcode: u8,
    /// Offset of the field's length prefix in the body.
    pub at: usize,
    pub length: u64,
    pub body: usize,
}

/// Why a walk stopped.
enum Stop {
    /// A fixed-size field (or a length prefix) runs past the body: the parser reports that
    /// itself, allocating nothing for it.
    Short,
    /// A length-prefixed field runs past the body.
    Out(FieldOutOfBounds),
}

/// A walk over a record body.
struct Fields<'a> {
    opcode: u8,
    body: &'a [u8],
    pos: usize,
}

impl Fields<'_> {
    /// Skips `n` fixed bytes.
    fn fixed(&mut self, n: usize) -> Result<(), Stop> {
        if self.body.len() - self.pos < n {
            return Err(Stop::Short);
        }
        self.pos += n;
        Ok(())
    }

    /// A little-endian length of `width` (4 or 8) bytes, then that many bytes; returns the
    /// end of the field.
    fn prefixed(&mut self, width: usize) -> Result<usize, Stop> {
        let start = self.pos;
        self.fixed(width)?;
        let mut b = [0u8; 8];
        b[..width].copy_from_slice(&self.body[start..start + width]);
        let length = u64::from_le_bytes(b);
        if length > (self.body.len() - self.pos) as u64 {
            return Err(Stop::Out(FieldOutOfBounds {
                opcode: self.opcode,
                at: start,
                length,
                body: self.body.len(),
            }));
        }
        self.pos += length as usize;
        Ok(self.pos)
    }

    fn string(&mut self) -> Result<(), Stop> {
        self.prefixed(4).map(|_| ())
    }

    /// A `u32` byte length, then `string -> string` pairs filling it.
    fn string_map(&mut self) -> Result<(), Stop> {
        let start = self.pos;
        let end = self.prefixed(4)?;
        let mut inner = Fields {
            opcode: self.opcode,
            body: &self.body[..end],
            pos: start + 4,
        };
        // The parser reads a pair past the map's end from what follows it: inside the map,
        // a cut pair is refused too.
        let cut = |at: usize| {
            Stop::Out(FieldOutOfBounds {
                opcode: self.opcode,
                at,
                length: 4,
                body: end,
            })
        };
        while inner.pos < end {
            for _ in 0..2 {
                let at = inner.pos;
                match inner.string() {
                    Err(Stop::Short) => return Err(cut(at)),
                    other => other?,
                }
            }
        }
        Ok(())
    }
}

/// Checks that every length-prefixed field of the `opcode` record `body` lies inside it.
/// Records of unknown opcodes, and fixed-size fields past the end (which the parser reports
/// itself), pass.
pub fn check_record(opcode: u8, body: &[u8]) -> Result<(), FieldOutOfBounds> {
    let mut f = Fields {
        opcode,
        body,
        pos: 0,
    };
    let walk = |f: &mut Fields<'_>| -> Result<(), Stop> {
        match opcode {
            op::HEADER => {
                f.string()?;
                f.string()
            }
            op::SCHEMA => {
                f.fixed(2)?;
                f.string()?;
                f.string()?;
                f.prefixed(4).map(|_| ())
            }
            op::CHANNEL => {
                f.fixed(4)?;
                f.string()?;
                f.string()?;
                f.string_map()
            }
            op::CHUNK => {
                f.fixed(28)?;
                f.string()?;
                f.prefixed(8).map(|_| ())
            }
            op::MESSAGE_INDEX => {
                f.fixed(2)?;
                f.prefixed(4).map(|_| ())
            }
            op::CHUNK_INDEX => {
                f.fixed(32)?;
                f.prefixed(4)?;
                f.fixed(8)?;
                f.string()
            }
            op::ATTACHMENT => {
                f.fixed(16)?;
                f.string()?;
                f.string()?;
                f.prefixed(8).map(|_| ())
            }
            op::ATTACHMENT_INDEX => {
                f.fixed(40)?;
                f.string()?;
                f.string()
            }
            op::STATISTICS => {
                f.fixed(42)?;
                f.prefixed(4).map(|_| ())
            }
            op::METADATA => {
                f.string()?;
                f.string_map()
            }
            op::METADATA_INDEX => {
                f.fixed(16)?;
                f.string()
            }
            _ => Ok(()),
        }
    };
    match walk(&mut f) {
        Ok(()) | Err(Stop::Short) => Ok(()),
        Err(Stop::Out(e)) => Err(e),
    }
}

/// Parses the `opcode` record `body` once its fields are checked by [`check_record`].
pub fn parse_record(opcode: u8, body: &[u8]) -> Result<mcap::records::Record<'_>, ReadError> {
    check_record(opcode, body)?;
    Ok(mcap::parse_record(opcode, body)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_string_longer_than_its_record_is_refused() {
        // Metadata: name "ab", then a map claiming 4 GiB.
        let mut body = 2u32.to_le_bytes().to_vec();
        body.extend_from_slice(b"ab");
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        let e = check_record(op::METADATA, &body).unwrap_err();
        assert_eq!(e.length, u64::from(u32::MAX));
        // The same map holding one pair whose value claims more than the map.
        let mut body = 0u32.to_le_bytes().to_vec();
        body.extend_from_slice(&12u32.to_le_bytes());
        body.extend_from_slice(&1u32.to_le_bytes());
        body.push(b'k');
        body.extend_from_slice(&100u32.to_le_bytes());
        body.extend_from_slice(b"vvv");
        assert!(check_record(op::METADATA, &body).is_err());
        let mut ok = 0u32.to_le_bytes().to_vec();
        ok.extend_from_slice(&10u32.to_le_bytes());
        ok.extend_from_slice(&1u32.to_le_bytes());
        ok.push(b'k');
        ok.extend_from_slice(&1u32.to_le_bytes());
        ok.push(b'v');
        assert_eq!(check_record(op::METADATA, &ok), Ok(()));
    }
}
