//! LZF, Marc Lehmann's liblzf format, as PCL's `binary_compressed` PCD layout uses it.
//!
//! Ours rather than a crate's: `lzf` 1.0 calls itself deprecated and returns a shorter output
//! without an error, and `pcd-rs` keeps its codec private to its own reader.

/// Decompresses an LZF stream that must give exactly `out_len` bytes; `None` if it is corrupt,
/// truncated or of another length.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(out_len);
    let mut i = 0;
    while i < input.len() {
        let ctrl = input[i] as usize;
        i += 1;
        if ctrl < 32 {
            // A literal run of ctrl + 1 bytes.
            let n = ctrl + 1;
            if i + n > input.len() || out.len() + n > out_len {
                return None;
            }
            out.extend_from_slice(&input[i..i + n]);
            i += n;
        } else {
            // A back reference: length (ctrl >> 5) + 2, extended by one byte when 7 + 2.
            let mut n = ctrl >> 5;
            if n == 7 {
                n += *input.get(i)? as usize;
                i += 1;
            }
            n += 2;
            let back = ((ctrl & 0x1f) << 8) + *input.get(i)? as usize + 1;
            i += 1;
            if back > out.len() || out.len() + n > out_len {
                return None;
            }
            let start = out.len() - back;
            // Byte by byte: a reference may overlap the bytes it produces.
            for k in 0..n {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    (out.len() == out_len).then_some(out)
}

/// Compresses into the LZF format (a greedy, hash-of-three matcher; liblzf decodes it).
pub fn lzf_compress(input: &[u8]) -> Vec<u8> {
    const MAX_OFF: usize = 1 << 13;
    const MAX_REF: usize = (1 << 8) + (1 << 3);
    fn literals(out: &mut Vec<u8>, lits: &[u8]) {
        for chunk in lits.chunks(32) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
    }
    let mut out = Vec::with_capacity(input.len() / 2 + 16);
    let mut table = vec![usize::MAX; 1 << 14];
    let (mut i, mut lit) = (0, 0);
    while i + 2 < input.len() {
        let h = ((input[i] as usize) << 16 | (input[i + 1] as usize) << 8 | input[i + 2] as usize)
            .wrapping_mul(2654435761)
            >> 10
            & ((1 << 14) - 1);
        let cand = table[h];
        table[h] = i;
        if cand != usize::MAX && i - cand <= MAX_OFF && input[cand..cand + 3] == input[i..i + 3] {
            let max = (input.len() - i).min(MAX_REF);
            let mut len = 3;
            while len < max && input[cand + len] == input[i + len] {
                len += 1;
            }
            literals(&mut out, &input[lit..i]);
            let (off, l) = (i - cand - 1, len - 2);
            if l < 7 {
                out.push((l << 5 | off >> 8) as u8);
            } else {
                out.push((7 << 5 | off >> 8) as u8);
                out.push((l - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            i += len;
            lit = i;
        } else {
            i += 1;
        }
    }
    literals(&mut out, &input[lit..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lzf_round_trips_and_refuses_corrupt_streams() {
        let mut data = Vec::new();
        for i in 0..20_000u32 {
            data.extend(((i / 7) as f32).to_le_bytes());
        }
        data.extend(b"aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa");
        let c = lzf_compress(&data);
        assert!(c.len() < data.len() / 2, "{} of {}", c.len(), data.len());
        assert_eq!(lzf_decompress(&c, data.len()).unwrap(), data);
        // Hand-made: literal "ab", then a back reference of 5 at distance 2 ("ababa").
        assert_eq!(
            lzf_decompress(&[1, b'a', b'b', 3 << 5, 1], 7).unwrap(),
            b"abababa"
        );
        assert!(lzf_decompress(&c[..c.len() - 3], data.len()).is_none());
        assert!(
            lzf_decompress(&[0x20, 9], 3).is_none(),
            "reference before the start"
        );
        assert!(lzf_decompress(&c, data.len() + 1).is_none());
    }
}
