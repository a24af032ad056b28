//! `raycast-gen bench --set room --n 100` as a test, for when the command-line binary is not at
//! hand: the same report through the library (ignored by default; run with
//! `cargo test -p raycast-gen --test main -- --ignored --nocapture room_generation_rate`).

use raycast_gen::bench::{bench, BenchOptions};
use raycast_gen::human::HumanModel;

#[test]
#[ignore = "a benchmark: minutes, and only meaningful on a quiet machine"]
fn room_generation_rate() {
    let model = HumanModel::default_human().unwrap();
    let o = BenchOptions::presets(
        "room",
        "-",
        640,
        480,
        100,
        None,
        dataset::Compression::Gzip1,
        3,
    )
    .unwrap();
    bench(&model, &o, &mut std::io::stdout()).unwrap();
}
