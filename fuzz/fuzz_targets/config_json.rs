//! A model folder's `config.json` (`fcn::checkpoint::read_config`, what `--model DIR` reads
//! first).
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let dir = depthseg_fuzz::scratch_dir().join("model");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("config.json"), data).unwrap();
    let _ = fcn::checkpoint::read_config(&dir);
});
