//! Fortran unformatted sequential records: `[i4 len][payload][i4 len]`, little-endian
//! (phantom-formats.md §1.1). The reader works on a byte slice and checks every length against
//! what is left, so a corrupt or hostile file can never make it allocate more than its own size.

use byteorder::{ByteOrder, LittleEndian as LE};
use std::borrow::Cow;
use std::ops::Range;

/// Writes a file record by record to a sink, through a buffer of about `SPILL` bytes, so a
/// dump never exists twice in memory (its arrays and its bytes).
pub struct RecordWriter<'a> {
    buf: Vec<u8>,
    sink: &'a mut dyn std::io::Write,
    /// The first write error; later records are dropped and [`finish`](Self::finish) reports it.
    err: Option<std::io::Error>,
}

/// Bytes the writer holds before handing them to its sink.
const SPILL: usize = 1 << 20;

impl<'a> RecordWriter<'a> {
    pub fn new(sink: &'a mut dyn std::io::Write) -> Self {
        RecordWriter {
            buf: Vec::new(),
            sink,
            err: None,
        }
    }
    /// Hand the buffer to the sink once it is large (after a whole record or a large part).
    fn spill(&mut self, at_least: usize) {
        if self.buf.len() >= at_least {
            if self.err.is_none()
                && let Err(e) = self.sink.write_all(&self.buf)
            {
                self.err = Some(e);
            }
            self.buf.clear();
        }
    }
    /// Write what is left; the first error of the whole file, if any.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.spill(0);
        match self.err.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
    /// Start a record whose payload is `len` bytes; the caller must then push exactly `len` bytes
    /// and call [`end`](Self::end).
    pub fn begin(&mut self, len: usize) {
        self.buf.extend_from_slice(&(len as u32).to_le_bytes());
    }
    /// Part of a record's payload, between [`begin`](Self::begin) and [`end`](Self::end).
    pub fn part(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        self.spill(SPILL);
    }
    pub fn end(&mut self, len: usize) {
        self.buf.extend_from_slice(&(len as u32).to_le_bytes());
        self.spill(SPILL);
    }
    pub fn record(&mut self, payload: &[u8]) {
        self.begin(payload.len());
        self.buf.extend_from_slice(payload);
        self.end(payload.len());
    }
    pub fn i4s(&mut self, v: &[i32]) {
        self.begin(4 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(4 * v.len());
    }
    pub fn i8s(&mut self, v: &[i64]) {
        self.begin(8 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(8 * v.len());
    }
    pub fn i1s(&mut self, v: &[i8]) {
        self.begin(v.len());
        self.buf.extend(v.iter().map(|&x| x as u8));
        self.end(v.len());
    }
    pub fn i2s(&mut self, v: &[i16]) {
        self.begin(2 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(2 * v.len());
    }
    pub fn f4s(&mut self, v: &[f32]) {
        self.begin(4 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(4 * v.len());
    }
    pub fn f8s(&mut self, v: &[f64]) {
        self.begin(8 * v.len());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.end(8 * v.len());
    }
    /// Tags: each exactly 16 bytes, space padded (never NUL).
    pub fn tags<S: AsRef<str>>(&mut self, tags: &[S]) {
        self.begin(16 * tags.len());
        for t in tags {
            self.buf.extend_from_slice(&pad(t.as_ref(), 16));
        }
        self.end(16 * tags.len());
    }
}

/// `s` left-aligned in `n` bytes, space padded, truncated if longer.
pub fn pad(s: &str, n: usize) -> Vec<u8> {
    let mut v: Vec<u8> = s.bytes().take(n).collect();
    v.resize(n, b' ');
    v
}

/// A source of records, read in turn: a byte slice ([`RecordReader`]) or a file
/// ([`FileRecords`]). Every error is a message, never a panic, and no length is trusted before
/// it is checked against what is left.
pub trait Records {
    fn at_end(&self) -> bool;
    /// The next record's payload.
    fn record(&mut self) -> Result<Cow<'_, [u8]>, String>;
    /// Entries `part` of a record that must hold exactly `n` values of `size` bytes; the
    /// others are passed over unread where the source allows.
    fn record_part(
        &mut self,
        n: usize,
        size: usize,
        part: Range<usize>,
        what: &str,
    ) -> Result<Cow<'_, [u8]>, String>;
    /// A record that must hold exactly `n` values of `size` bytes.
    fn record_of(&mut self, n: usize, size: usize, what: &str) -> Result<Cow<'_, [u8]>, String> {
        self.record_part(n, size, 0..n, what)
    }
}

/// The message for a record of `len` bytes at byte `at` where `n` × `size` were expected.
fn wrong_length(at: u64, what: &str, len: usize, n: usize, size: usize) -> String {
    format!("record at byte {at} ({what}) has {len} bytes, expected {n} × {size}")
}

/// Reads records from a byte slice.
pub struct RecordReader<'a> {
    data: &'a [u8],
    pub pos: usize,
}

impl<'a> RecordReader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        RecordReader { data, pos: 0 }
    }
    fn next(&mut self) -> Result<&'a [u8], String> {
        let rest = self.data.len() - self.pos;
        if rest < 4 {
            return Err(format!(
                "truncated: end of file at byte {} where a record was expected",
                self.pos
            ));
        }
        let len = LE::read_i32(&self.data[self.pos..]);
        let len = checked_length(self.pos as u64, len, rest as u64)?;
        let start = self.pos + 4;
        let tail = LE::read_i32(&self.data[start + len..]);
        check_tail(self.pos as u64, len, tail)?;
        self.pos = start + len + 4;
        Ok(&self.data[start..start + len])
    }
}

impl Records for RecordReader<'_> {
    fn at_end(&self) -> bool {
        self.pos >= self.data.len()
    }
    fn record(&mut self) -> Result<Cow<'_, [u8]>, String> {
        self.next().map(Cow::Borrowed)
    }
    fn record_part(
        &mut self,
        n: usize,
        size: usize,
        part: Range<usize>,
        what: &str,
    ) -> Result<Cow<'_, [u8]>, String> {
        let at = self.pos as u64;
        let r = self.next()?;
        if r.len() != n.saturating_mul(size) {
            return Err(wrong_length(at, what, r.len(), n, size));
        }
        Ok(Cow::Borrowed(&r[part.start * size..part.end * size]))
    }
}

/// A record's leading length checked: not split into sub-records, and within the `rest`
/// bytes left from byte `at` (with both markers).
fn checked_length(at: u64, len: i32, rest: u64) -> Result<usize, String> {
    if len < 0 {
        return Err(format!(
            "record at byte {at} is split into sub-records (over 2 GB), which is not supported"
        ));
    }
    if len as u64 + 8 > rest {
        return Err(format!(
            "truncated: record at byte {at} claims {len} bytes but only {} remain",
            rest.saturating_sub(8)
        ));
    }
    Ok(len as usize)
}

fn check_tail(at: u64, len: usize, tail: i32) -> Result<(), String> {
    if tail as i64 != len as i64 {
        return Err(format!(
            "corrupt record at byte {at}: leading length {len} but trailing {tail}"
        ));
    }
    Ok(())
}

/// Reads records from a file without holding it whole: a record's unwanted entries are
/// passed over by seeking, so a rank reads only its share of each particle array.
pub struct FileRecords {
    f: std::io::BufReader<std::fs::File>,
    pos: u64,
    len: u64,
}

impl FileRecords {
    pub fn open(path: &std::path::Path) -> std::io::Result<Self> {
        let f = std::fs::File::open(path)?;
        let len = f.metadata()?.len();
        Ok(FileRecords {
            f: std::io::BufReader::with_capacity(1 << 20, f),
            pos: 0,
            len,
        })
    }
    fn io(&self, e: std::io::Error) -> String {
        format!("read error near byte {}: {e}", self.pos)
    }
    fn bytes(&mut self, n: usize) -> Result<Vec<u8>, String> {
        use std::io::Read;
        let mut v = vec![0u8; n];
        self.f.read_exact(&mut v).map_err(|e| self.io(e))?;
        self.pos += n as u64;
        Ok(v)
    }
    fn skip(&mut self, n: u64) -> Result<(), String> {
        self.f.seek_relative(n as i64).map_err(|e| self.io(e))?;
        self.pos += n;
        Ok(())
    }
    fn marker(&mut self) -> Result<i32, String> {
        Ok(LE::read_i32(&self.bytes(4)?))
    }
    /// The next record's checked length (its leading marker read).
    fn open_record(&mut self) -> Result<(u64, usize), String> {
        let at = self.pos;
        let rest = self.len - self.pos;
        if rest < 4 {
            return Err(format!(
                "truncated: end of file at byte {at} where a record was expected"
            ));
        }
        let len = self.marker()?;
        Ok((at, checked_length(at, len, rest)?))
    }
    fn close_record(&mut self, at: u64, len: usize) -> Result<(), String> {
        let tail = self.marker()?;
        check_tail(at, len, tail)
    }
}

impl Records for FileRecords {
    fn at_end(&self) -> bool {
        self.pos >= self.len
    }
    fn record(&mut self) -> Result<Cow<'_, [u8]>, String> {
        let (at, len) = self.open_record()?;
        let v = self.bytes(len)?;
        self.close_record(at, len)?;
        Ok(Cow::Owned(v))
    }
    fn record_part(
        &mut self,
        n: usize,
        size: usize,
        part: Range<usize>,
        what: &str,
    ) -> Result<Cow<'_, [u8]>, String> {
        let (at, len) = self.open_record()?;
        if len != n.saturating_mul(size) {
            return Err(wrong_length(at, what, len, n, size));
        }
        self.skip((part.start * size) as u64)?;
        let v = self.bytes(part.len() * size)?;
        self.skip(((n - part.end) * size) as u64)?;
        self.close_record(at, len)?;
        Ok(Cow::Owned(v))
    }
}

pub fn read_tags(payload: &[u8]) -> Vec<String> {
    payload
        .chunks_exact(16)
        .map(|c| String::from_utf8_lossy(c).trim_end().to_string())
        .collect()
}
