//! Unpacking a chunk without trusting it. mcap's own chunk reader sizes its buffers from
//! lengths read out of the file (the chunk's uncompressed size, each inner record's length),
//! so one flipped byte asked it for exabytes and aborted the process. Here every length is
//! checked against what is really there before anything is allocated: the packed bytes
//! against the record that holds them, the unpacked size against [`MAX_CHUNK_BYTES`], and
//! each inner record against the unpacked bytes.

use mcap::read::parse_record;
use mcap::records::{ChunkHeader, Record};
use std::io::Read;

/// The largest chunk a reader unpacks. The recorder writes 1 MiB chunks; other writers
/// (Foxglove, the mcap CLI) default to a few MiB. A header asking for more is corrupt.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// Opcode and length prefix of every MCAP record.
const RECORD_HEADER: usize = 9;

/// The records of one chunk, in order; the first problem ends the list with an error
/// (what was read before it stays usable, as with a truncated file).
pub fn chunk_records(
    header: &ChunkHeader,
    packed: &[u8],
) -> (Vec<Record<'static>>, Option<String>) {
    let bytes = match unpack(header, packed) {
        Ok(b) => b,
        Err(e) => return (Vec::new(), Some(e)),
    };
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < bytes.len() {
        let Some((op, body, next)) = inner_frame(&bytes, pos) else {
            let e = format!(
                "a record inside the chunk at byte {pos} of its {} unpacked bytes runs past its end",
                bytes.len()
            );
            return (out, Some(e));
        };
        match parse_record(op, body) {
            Ok(r) => out.push(r.into_owned()),
            Err(e) => return (out, Some(e.to_string())),
        }
        pos = next;
    }
    (out, None)
}

/// The chunk's records as one buffer, checked against its header's size and checksum.
fn unpack(header: &ChunkHeader, packed: &[u8]) -> Result<Vec<u8>, String> {
    let size = header.uncompressed_size;
    if size > MAX_CHUNK_BYTES {
        return Err(format!(
            "the chunk says it unpacks to {size} bytes, more than a reader accepts ({MAX_CHUNK_BYTES})"
        ));
    }
    let bytes = match header.compression.as_str() {
        "" => packed.to_vec(),
        "zstd" => {
            // At most one byte past the stated size is read, so a lie costs nothing.
            let mut out = Vec::new();
            zstd::stream::read::Decoder::new(packed)
                .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                .map_err(|e| format!("the chunk's zstd data is broken: {e}"))?;
            out
        }
        other => {
            return Err(format!(
                "the chunk is compressed with {other:?}, which this reader does not unpack (zstd or none)"
            ));
        }
    };
    if bytes.len() as u64 != size {
        return Err(format!(
            "the chunk says it unpacks to {size} bytes but holds {}",
            bytes.len()
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&bytes);
        if crc != header.uncompressed_crc {
            return Err(format!(
                "the chunk's checksum is {crc:#010x}, its header says {:#010x}",
                header.uncompressed_crc
            ));
        }
    }
    Ok(bytes)
}

/// The record at `pos` of `data`: opcode, body and where the next one starts; `None` when
/// its length runs past the end of `data`.
pub(crate) fn inner_frame(data: &[u8], pos: usize) -> Option<(u8, &[u8], usize)> {
    let head = data.get(pos..pos.checked_add(RECORD_HEADER)?)?;
    let len = u64::from_le_bytes(head[1..].try_into().ok()?);
    let start = pos + RECORD_HEADER;
    let end = start.checked_add(usize::try_from(len).ok()?)?;
    Some((head[0], data.get(start..end)?, end))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(compression: &str, size: u64, crc: u32, packed: u64) -> ChunkHeader {
        ChunkHeader {
            message_start_time: 0,
            message_end_time: 0,
            uncompressed_size: size,
            uncompressed_crc: crc,
            compression: compression.into(),
            compressed_size: packed,
        }
    }

    #[test]
    fn a_huge_stated_size_is_refused_before_unpacking() {
        let (recs, e) = chunk_records(&header("zstd", 3_691_300_659_239_464_046, 0, 4), b"abcd");
        assert!(recs.is_empty());
        assert!(e.unwrap().contains("more than a reader accepts"));
    }

    #[test]
    fn an_inner_length_past_the_end_is_an_error_not_an_allocation() {
        // A Metadata record (opcode 0x0C) whose length says u64::MAX / 2.
        let mut body = vec![0x0C];
        body.extend_from_slice(&(u64::MAX / 2).to_le_bytes());
        body.extend_from_slice(b"xyz");
        let n = body.len() as u64;
        let (recs, e) = chunk_records(&header("", n, 0, n), &body);
        assert!(recs.is_empty());
        assert!(e.unwrap().contains("runs past its end"));
    }

    #[test]
    fn a_size_that_lies_or_a_bad_checksum_is_refused() {
        let packed = zstd::bulk::compress(&[0u8; 100], 1).unwrap();
        let n = packed.len() as u64;
        let e = chunk_records(&header("zstd", 50, 0, n), &packed).1.unwrap();
        assert!(e.contains("holds 51"), "{e}");
        let e = chunk_records(&header("zstd", 100, 1, n), &packed)
            .1
            .unwrap();
        assert!(e.contains("checksum"), "{e}");
        let e = chunk_records(&header("lz4", 100, 0, n), &packed).1.unwrap();
        assert!(e.contains("does not unpack"), "{e}");
    }
}
