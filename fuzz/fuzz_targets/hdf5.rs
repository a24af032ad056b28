//! The frame reader on a `.h5` file (`dataset::frames::FrameFile`), seeded by tools/fuzz.sh.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| depthseg_fuzz::frames("case.h5", data));
