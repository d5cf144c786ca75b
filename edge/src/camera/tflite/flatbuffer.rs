//! A bounds-checked reader of FlatBuffers tables, vectors and strings.
//!
//! The workspace forbids `unsafe` code, and the `flatbuffers` crate's generated accessors are
//! `unsafe` (they trust a verifier run before them), so this module reads the wire format
//! directly (see the FlatBuffers "internals" documentation): every read checks its range and
//! fails with the byte offset it could not read, so a corrupt or truncated file is an error,
//! never a panic. [`super::schema`] names the TFLite fields on top of it.

/// A read that fell outside the buffer or met an impossible value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("corrupt flatbuffer at byte {offset}: {what}")]
pub struct FlatbufferError {
    /// Byte offset in the file of the failed read.
    pub offset: usize,
    /// What was being read.
    pub what: &'static str,
}

pub(crate) type Result<T> = std::result::Result<T, FlatbufferError>;

fn bytes<'a>(buf: &'a [u8], pos: usize, len: usize, what: &'static str) -> Result<&'a [u8]> {
    pos.checked_add(len)
        .and_then(|end| buf.get(pos..end))
        .ok_or(FlatbufferError { offset: pos, what })
}

fn u16_at(buf: &[u8], pos: usize, what: &'static str) -> Result<u16> {
    let b = bytes(buf, pos, 2, what)?;
    Ok(u16::from_le_bytes([b[0], b[1]]))
}

fn u32_at(buf: &[u8], pos: usize, what: &'static str) -> Result<u32> {
    let b = bytes(buf, pos, 4, what)?;
    Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Follows the unsigned offset stored at `pos` (relative to `pos`).
fn follow(buf: &[u8], pos: usize, what: &'static str) -> Result<usize> {
    let off = u32_at(buf, pos, what)? as usize;
    pos.checked_add(off)
        .filter(|p| *p < buf.len())
        .ok_or(FlatbufferError { offset: pos, what })
}

/// A table: its position and its vtable.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Table<'a> {
    buf: &'a [u8],
    pos: usize,
    vtable: usize,
    vtable_len: usize,
}

impl<'a> Table<'a> {
    /// The root table of `buf`.
    pub(crate) fn root(buf: &'a [u8]) -> Result<Self> {
        Self::at(buf, follow(buf, 0, "root offset")?)
    }

    fn at(buf: &'a [u8], pos: usize) -> Result<Self> {
        let what = "table vtable offset";
        let soff = i64::from(u32_at(buf, pos, what)? as i32);
        let vtable = usize::try_from(pos as i64 - soff)
            .map_err(|_| FlatbufferError { offset: pos, what })?;
        let vtable_len = usize::from(u16_at(buf, vtable, "vtable length")?);
        bytes(buf, vtable, vtable_len, "vtable")?;
        if vtable_len < 4 || vtable_len % 2 != 0 {
            return Err(FlatbufferError {
                offset: vtable,
                what: "vtable length",
            });
        }
        Ok(Table {
            buf,
            pos,
            vtable,
            vtable_len,
        })
    }

    /// Byte position of field `id` (the field's index in the schema), if present.
    fn field(&self, id: usize) -> Result<Option<usize>> {
        let slot = 4 + 2 * id;
        if slot + 2 > self.vtable_len {
            return Ok(None);
        }
        let off = u16_at(self.buf, self.vtable + slot, "vtable slot")?;
        Ok((off != 0).then_some(self.pos + usize::from(off)))
    }

    /// The scalar field `id` of `N` bytes, little-endian, or `None` when absent.
    fn raw<const N: usize>(&self, id: usize, what: &'static str) -> Result<Option<[u8; N]>> {
        match self.field(id)? {
            None => Ok(None),
            Some(p) => {
                let b = bytes(self.buf, p, N, what)?;
                let mut out = [0; N];
                out.copy_from_slice(b);
                Ok(Some(out))
            }
        }
    }

    pub(crate) fn u8(&self, id: usize, default: u8, what: &'static str) -> Result<u8> {
        Ok(self.raw::<1>(id, what)?.map_or(default, |b| b[0]))
    }

    pub(crate) fn bool(&self, id: usize, what: &'static str) -> Result<bool> {
        Ok(self.u8(id, 0, what)? != 0)
    }

    pub(crate) fn i32(&self, id: usize, default: i32, what: &'static str) -> Result<i32> {
        Ok(self.raw::<4>(id, what)?.map_or(default, i32::from_le_bytes))
    }

    pub(crate) fn u32(&self, id: usize, default: u32, what: &'static str) -> Result<u32> {
        Ok(self.raw::<4>(id, what)?.map_or(default, u32::from_le_bytes))
    }

    pub(crate) fn u64(&self, id: usize, default: u64, what: &'static str) -> Result<u64> {
        Ok(self.raw::<8>(id, what)?.map_or(default, u64::from_le_bytes))
    }

    /// The sub-table of field `id`.
    pub(crate) fn table(&self, id: usize, what: &'static str) -> Result<Option<Table<'a>>> {
        match self.field(id)? {
            None => Ok(None),
            Some(p) => Ok(Some(Table::at(self.buf, follow(self.buf, p, what)?)?)),
        }
    }

    /// The vector of field `id`, its elements `elem` bytes wide.
    pub(crate) fn vector(
        &self,
        id: usize,
        elem: usize,
        what: &'static str,
    ) -> Result<Option<Vector<'a>>> {
        match self.field(id)? {
            None => Ok(None),
            Some(p) => {
                let start = follow(self.buf, p, what)?;
                let len = u32_at(self.buf, start, what)? as usize;
                let size = len.checked_mul(elem).ok_or(FlatbufferError {
                    offset: start,
                    what,
                })?;
                bytes(self.buf, start + 4, size, what)?;
                Ok(Some(Vector {
                    buf: self.buf,
                    start: start + 4,
                    len,
                    elem,
                }))
            }
        }
    }

    /// The string of field `id` (UTF-8 checked).
    pub(crate) fn string(&self, id: usize, what: &'static str) -> Result<Option<&'a str>> {
        match self.vector(id, 1, what)? {
            None => Ok(None),
            Some(v) => std::str::from_utf8(v.bytes())
                .map(Some)
                .map_err(|_| FlatbufferError {
                    offset: v.start,
                    what,
                }),
        }
    }

    /// The `i32` vector of field `id`, copied (empty when absent).
    pub(crate) fn i32s(&self, id: usize, what: &'static str) -> Result<Vec<i32>> {
        Ok(self.vector(id, 4, what)?.map_or_else(Vec::new, |v| {
            v.bytes()
                .chunks_exact(4)
                .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        }))
    }
}

/// A vector of scalars or of offsets to tables.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Vector<'a> {
    buf: &'a [u8],
    start: usize,
    len: usize,
    elem: usize,
}

impl<'a> Vector<'a> {
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The element bytes (range checked when the vector was read).
    pub(crate) fn bytes(&self) -> &'a [u8] {
        self.buf
            .get(self.start..self.start + self.len * self.elem)
            .unwrap_or_default()
    }

    /// Element `i` of a vector of tables.
    pub(crate) fn table(&self, i: usize, what: &'static str) -> Result<Table<'a>> {
        if i >= self.len || self.elem != 4 {
            return Err(FlatbufferError {
                offset: self.start,
                what,
            });
        }
        let p = self.start + 4 * i;
        Table::at(self.buf, follow(self.buf, p, what)?)
    }
}
