//! The LZF decoder (`dataset::frames::lzf_decompress`): the first two bytes give the expected
//! output length, the rest is the stream; and the encoder's output of the same bytes decodes
//! back to them.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let out_len = u16::from_le_bytes([data[0], data[1]]) as usize;
    if let Some(out) = dataset::frames::lzf_decompress(&data[2..], out_len) {
        assert_eq!(out.len(), out_len);
    }
    let packed = dataset::frames::lzf_compress(data);
    assert_eq!(
        dataset::frames::lzf_decompress(&packed, data.len()).as_deref(),
        Some(data),
        "round trip"
    );
});
