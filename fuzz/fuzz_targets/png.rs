//! The frame reader on a `.png` file (`dataset::frames::FrameFile`), seeded by tools/fuzz.sh.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| depthseg_fuzz::frames("case.png", data));
